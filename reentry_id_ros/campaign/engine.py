"""Where identification tasks run: in this process, or on a Dask distributed cluster.

An engine maps a picklable task function over an iterable of tasks and yields an
:class:`Outcome` for each task as it completes (not in submission order):

* :class:`SerialEngine` -- in-process, one task after the other; the batched kernel uses
  ``numba.get_num_threads()`` threads (see :mod:`.core.integration`).
* :class:`DaskEngine` -- ``dask.distributed``: a ``LocalCluster`` of ``workers`` processes on this
  machine (one per core by default, one task thread each, bound to 127.0.0.1, dashboard off unless
  asked), or an existing cluster reached at ``tcp://HOST:PORT``.  Every task runs with one kernel
  thread (:func:`run_with_one_kernel_thread`): the cluster's processes are the parallelism.

The function and its task travel to the workers by pickle, so a task should carry what it needs
(a window's stamps, states and inputs, and the settings) and nothing bulky.  A worker that dies
mid-task is replaced (a LocalCluster's nanny restarts it) and the scheduler reruns its tasks
elsewhere; each task still yields exactly one outcome.  A task that raises, or that the cluster
gives up on (``distributed.scheduler.allowed-failures`` worker deaths), yields an outcome with a
one-line ``error`` and the others go on.  The numbers do not depend on the engine: a task's
result is a function of the task alone (its seed travels with it).
"""
import logging
import os
import sys
from dataclasses import dataclass

ENGINES = ('serial', 'dask')

#: Environment of each worker process a :class:`DaskEngine` starts: one thread for the batched
#: kernel (``numba.get_num_threads()``, docs/performance.md) and for any BLAS or OpenMP pool.
WORKER_ENVIRONMENT = {'NUMBA_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1', 'MKL_NUM_THREADS': '1',
                      'OPENBLAS_NUM_THREADS': '1'}

#: Tasks submitted but not yet yielded, per worker thread of the cluster: enough to keep every
#: worker busy, few enough that a long campaign does not hold all its windows in memory at once.
IN_FLIGHT_PER_THREAD = 16


@dataclass
class Outcome:
    """What became of one task.

    ``index`` is the task's position in the iterable given to ``map``; ``value`` is what the
    function returned, or None with ``error`` a one-line reason when the task raised or was lost.
    """

    index: int
    value: object = None
    error: str = None


def _one_line(exc):
    return f'{type(exc).__name__}: {exc}'.splitlines()[0]


def run_with_one_kernel_thread(function, task):
    """Call ``function(task)`` with one batched-kernel thread (this thread's numba setting)."""
    import numba
    numba.set_num_threads(1)
    return function(task)


class SerialEngine:
    """Run the tasks one after the other in this process."""

    name = 'serial'

    def describe(self):
        """Return one line saying where the tasks run."""
        return 'serial engine (in-process)'

    @property
    def threads(self):
        """Return the number of tasks that run at once (1)."""
        return 1

    def map(self, function, tasks, progress=None):
        """Yield an :class:`Outcome` of ``function(task)`` for each task, in order."""
        for index, task in enumerate(tasks):
            try:
                outcome = Outcome(index, function(task))
            except Exception as exc:  # noqa: BLE001 - one failed task must not stop the others
                outcome = Outcome(index, error=_one_line(exc))
            if progress is not None:
                progress.update()
            yield outcome

    def close(self):
        """Nothing to release."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class DaskEngine:
    """Run the tasks on a Dask distributed cluster: a LocalCluster here, or ``scheduler``'s."""

    name = 'dask'

    def __init__(self, workers=None, scheduler=None, dashboard=False,
                 silence_logs=logging.ERROR):
        from distributed import Client, LocalCluster
        self._cluster = None
        self._dashboard = dashboard
        if scheduler is not None:
            if workers is not None:
                raise ValueError('--workers starts a local cluster; with --scheduler the '
                                 "cluster's own workers run the tasks")
            self.client = Client(scheduler, timeout='30s')
        else:
            n_workers = workers or len(os.sched_getaffinity(0)) or 1   # cores usable here
            # The scheduler serves HTTP (health, metrics) even without the dashboard: on a
            # free loopback port then, on 8787 (or the next free one) with it.
            # a nanny writes its pre-spawn environment (one OpenMP, MKL and OpenBLAS thread)
            # into this process's os.environ at each worker start: put the caller's back here
            # and at close, or its later subprocesses inherit one BLAS thread and round LAPACK
            # otherwise (seen on AVX2 machines)
            import dask
            self._saved = {k: os.environ.get(k) for k in set(WORKER_ENVIRONMENT) | set(
                dask.config.get('distributed.nanny.pre-spawn-environ', {}))}
            try:
                self._cluster = LocalCluster(
                    n_workers=n_workers, threads_per_worker=1, processes=True,
                    host='127.0.0.1', scheduler_kwargs=dict(
                        dashboard=dashboard,
                        dashboard_address='127.0.0.1:8787' if dashboard else '127.0.0.1:0'),
                    silence_logs=silence_logs, env=dict(WORKER_ENVIRONMENT))
            finally:
                self._restore_environment()
            try:
                self.client = Client(self._cluster)
            except BaseException:
                self._cluster.close()
                raise
        self.scheduler = self.client.scheduler.address

    def describe(self):
        """Return one line saying where the tasks run."""
        where = 'a local cluster' if self._cluster is not None else 'the cluster at'
        line = (f'dask engine: {where} {self.scheduler}, {len(self.client.nthreads())} '
                f'workers, {self.threads} task threads')
        if self._dashboard:
            line += f', dashboard {self.client.dashboard_link}'
        return line

    @property
    def threads(self):
        """Return the number of tasks the cluster runs at once (its worker threads)."""
        return max(1, sum(self.client.nthreads().values()))

    def worker_pids(self):
        """Return ``{worker address: process id}`` of the cluster's workers."""
        return self.client.run(os.getpid)

    def map(self, function, tasks, progress=None):
        """Yield an :class:`Outcome` for each task as it completes.

        Tasks are taken from ``tasks`` lazily and submitted while earlier ones run, at most
        :data:`IN_FLIGHT_PER_THREAD` per worker thread ahead.  Closing the generator (or Ctrl-C)
        cancels the tasks not yet yielded.
        """
        from distributed import as_completed
        completed = as_completed()
        pending = {}    # key -> (task index, future), submitted and not yet yielded
        limit = IN_FLIGHT_PER_THREAD * self.threads

        def outcome(future):
            index = pending.pop(future.key)[0]
            try:
                result = Outcome(index, future.result())
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker after repeated deaths
                result = Outcome(index, error=_one_line(exc))
            future.release()
            if progress is not None:
                progress.update()
            return result

        try:
            for index, task in enumerate(tasks):
                future = self.client.submit(run_with_one_kernel_thread, function, task,
                                            pure=False)
                pending[future.key] = (index, future)
                completed.add(future)
                while len(pending) >= limit or completed.has_ready():
                    yield outcome(next(completed))
            for future in completed:
                yield outcome(future)
        finally:
            if pending:
                self.client.cancel([future for _, future in pending.values()], force=True)

    def _restore_environment(self):
        for key, value in self._saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value

    def close(self):
        """Disconnect; shut the local cluster down if this engine started it."""
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._restore_environment()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


#: Windows from which a campaign on one machine runs on the local cluster by default; below,
#: in-process.  Measured end to end (``benchmarks/campaign_benchmark.py --end-to-end``, the
#: default pipeline, 2 cores, 2026-12-16): 10 windows 3.0 s serial against 4.5 s on the cluster
#: (its start), 100 windows 15.3 s against 12.7 s, 1,000 windows see docs/campaigns.md;
#: the two lines cross near 40 windows.
LOCAL_CLUSTER_FROM_WINDOWS = 40


def default_engine(windows):
    """Return (engine name, reason) of a campaign of about ``windows`` windows on one machine.

    ``windows`` None (not known from the bags' summaries): the local cluster.
    """
    if windows is not None and windows < LOCAL_CLUSTER_FROM_WINDOWS:
        return 'serial', (f'{windows} windows, fewer than the {LOCAL_CLUSTER_FROM_WINDOWS} from '
                          'which the local cluster measured faster end to end')
    known = 'windows not counted' if windows is None else f'{windows} windows'
    return 'dask', (f'{known}, the local cluster measured faster from '
                    f'{LOCAL_CLUSTER_FROM_WINDOWS} on')


def study_engine(workers, scheduler=None):
    """Return the engine of the bench or a study: ``scheduler``'s cluster, else ``workers``'.

    One worker runs in-process (the kernel's threads parallel over candidates); more start a
    local cluster of that many processes.
    """
    if scheduler is not None:
        return open_engine('dask', scheduler=scheduler)
    if workers <= 1:
        return open_engine('serial')
    return open_engine('dask', workers=workers)


def map_tasks(engine, function, tasks, on_outcome):
    """Map ``function`` over ``tasks`` on ``engine``, ``on_outcome(outcome)`` as each completes.

    Return True if Ctrl-C stopped the map (the tasks not yet finished are cancelled, the
    outcomes already handed on are kept), else False.
    """
    outcomes = engine.map(function, tasks)
    try:
        for outcome in outcomes:
            on_outcome(outcome)
    except KeyboardInterrupt:
        outcomes.close()
        return True
    return False


def run_study_tasks(function, tasks, workers, scheduler=None, desc='study', progress=True):
    """Run ``function`` over ``tasks`` with a progress bar; one task per flight of a study.

    On :func:`study_engine` (``workers``, ``scheduler``).  Return (values, failures
    [(task, error text)], interrupted, the engine's description); Ctrl-C stops the map and keeps
    what came back (``interrupted`` True).
    """
    from tqdm import tqdm
    values, failures = [], []
    bar = tqdm(total=len(tasks), unit='flight', disable=not progress, file=sys.stderr,
               desc=desc)

    def collect(outcome):
        if outcome.error is None:
            values.append(outcome.value)
        else:
            failures.append((tasks[outcome.index], outcome.error))
        bar.update()

    with study_engine(workers, scheduler) as engine:
        try:
            interrupted = map_tasks(engine, function, tasks, collect)
        finally:
            bar.close()
        return values, failures, interrupted, engine.describe()


def open_engine(name, workers=None, scheduler=None, dashboard=False):
    """Return the engine ``name`` (``serial`` or ``dask``); ``scheduler`` implies dask."""
    if scheduler is not None and name == 'serial':
        raise ValueError('--scheduler runs the tasks on a Dask cluster; it needs --engine dask')
    if name == 'serial':
        if workers not in (None, 1):
            raise ValueError('--workers needs --engine dask (the serial engine runs in-process)')
        return SerialEngine()
    if name == 'dask':
        return DaskEngine(workers=workers, scheduler=scheduler, dashboard=dashboard)
    raise ValueError(f'unknown engine {name!r}; choose from {list(ENGINES)}')
