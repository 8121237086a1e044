"""Every table of README.md and docs/*.md that lists code facts agrees with the code.

The tables are parsed as markdown and each row is looked up in the code, so a table and the code
changed together keep passing: topic tables (name, type, QoS, the names or fields a message
carries) against ``io/messages.py``; node tables (what each node subscribes and publishes)
against the nodes themselves, built in a separate process; node parameter tables (name, default,
range, read-only) against each node module's ``SPECS``; command-line option tables against the
argparse parsers of ``reentry-id``; CSV column tables against ``io/estimates.py`` and
``campaign/runner.py``; and every path named in a table exists.
"""
import argparse
import fnmatch
import importlib
import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT, ros_domain
from reentry_id_ros.core.model import telemetry
from reentry_id_ros.core.model.parameters import SUM_UNITS
from reentry_id_ros.io import messages
from reentry_id_ros.nodes.controller import GAIN_NAMES

DOCS = [ROOT / 'README.md'] + sorted((ROOT / 'docs').glob('*.md'))
TICKS = re.compile(r'`([^`]+)`')


# --- markdown -----------------------------------------------------------------------------------
def _cells(line):
    return [c.strip().replace('\\|', '|')
            for c in re.split(r'(?<!\\)\|', line.strip().strip('|'))]


def tables(path):
    """Return [(heading, header cells, rows of cells)] of every table in the markdown ``path``."""
    found, heading, lines = [], '', path.read_text().splitlines()
    k = 0
    while k < len(lines):
        line = lines[k]
        if line.startswith('#'):
            heading = line.lstrip('#').strip()
        separator = k + 1 < len(lines) and re.match(r'^\|[\s:|-]+\|$', lines[k + 1])
        if line.startswith('|') and separator:
            header, rows = _cells(line), []
            k += 2
            while k < len(lines) and lines[k].startswith('|'):
                rows.append(_cells(lines[k]))
                k += 1
            found.append((heading, header, rows))
            continue
        k += 1
    return found


def all_tables(select):
    """Return [(doc, heading, header, rows)] of the tables of every doc that ``select`` takes."""
    return [(doc, heading, header, rows) for doc in DOCS for heading, header, rows in tables(doc)
            if select(heading, header)]


def ticked(text):
    return TICKS.findall(text)


def _id(table):
    doc, heading, header, _ = table
    return f'{doc.name}:{heading[:40]}:{header[0]}'


# --- topics -------------------------------------------------------------------------------------
def _topic_of(word):
    """Return the contract topic a word of a doc names (full name, last part or plain words)."""
    word = word.strip().strip('`')
    aliases = {'truth': messages.TRUTH_PARAMETERS_TOPIC,
               'estimates': messages.ESTIMATED_PARAMETERS_TOPIC,
               'fused estimates': messages.FUSED_PARAMETERS_TOPIC,
               'status': messages.STATUS_TOPIC}
    for topic in messages.TOPIC_TYPES:
        if word in (topic, topic.rsplit('/', 1)[-1]) or word.lower().replace(' ', '_') == \
                topic.rsplit('/', 1)[-1]:
            return topic
    return aliases.get(word.lower())


def names_on(topic):
    """Return the ``name`` entries of the JointState the code publishes on ``topic`` (or None)."""
    m = messages
    builders = {
        m.STATES_TOPIC: lambda: m.states_msg(0.0, np.zeros(len(telemetry.STATE_NAMES))),
        m.CONTROLS_TOPIC: lambda: m.controls_msg(0.0, np.zeros(len(telemetry.INPUT_NAMES))),
        m.WIND_TOPIC: lambda: m.wind_msg(0.0, np.zeros(len(telemetry.WIND_NAMES))),
        m.TRUTH_PARAMETERS_TOPIC: lambda: m.parameters_msg(0.0, np.zeros(16)),
        m.ESTIMATED_PARAMETERS_TOPIC: lambda: m.parameters_msg(0.0, np.zeros(16), 0.0,
                                                               np.zeros(16), np.zeros(2)),
        m.FUSED_PARAMETERS_TOPIC: lambda: m.parameters_msg(0.0, np.zeros(16), 0.0,
                                                           np.zeros(16), np.zeros(2)),
        m.SURFACE_COMMANDS_TOPIC: lambda: m.surface_commands_msg(0.0, np.zeros(3)),
        m.CONTROLLER_GAINS_TOPIC: lambda: m.controller_gains_msg(0.0, GAIN_NAMES,
                                                                 np.zeros(len(GAIN_NAMES))),
    }
    return list(builders[topic]().name) if topic in builders else None


def units_on(topic):
    """Return {name: unit} of the values the code puts on ``topic`` (where it states them)."""
    t = telemetry
    units = {messages.STATES_TOPIC: dict(zip(t.STATE_NAMES, t.STATE_UNITS)),
             messages.CONTROLS_TOPIC: dict(zip(t.INPUT_NAMES, t.INPUT_UNITS)),
             messages.SURFACE_COMMANDS_TOPIC: dict(zip(t.INPUT_NAMES, t.INPUT_UNITS)),
             messages.WIND_TOPIC: dict(zip(t.WIND_NAMES, t.WIND_UNITS)),
             messages.ESTIMATED_PARAMETERS_TOPIC: dict(SUM_UNITS),
             messages.FUSED_PARAMETERS_TOPIC: dict(SUM_UNITS)}
    return units.get(topic, {})


def message_fields(topic):
    """Return the field names of ``topic``'s message class and of the messages it holds."""
    fields = messages.TOPIC_CLASSES[topic].get_fields_and_field_types()
    out = set(fields)
    for kind in fields.values():
        inner = re.fullmatch(r'sequence<(\w+)/(\w+)>', kind)
        if inner:       # e.g. DiagnosticArray.status: DiagnosticStatus's fields
            module = importlib.import_module(f'{inner.group(1)}.msg')
            out |= set(getattr(module, inner.group(2)).get_fields_and_field_types())
    return out


def _qos_words(text):
    text = text.lower().replace('transient_local', 'transient local')
    reliability = 'best effort' if 'best effort' in text or 'best_effort' in text else \
        'reliable' if 'reliable' in text else None
    durability = 'transient local' if 'transient local' in text else \
        'volatile' if 'volatile' in text else None
    depth = re.findall(r'\d+', text)
    return reliability, durability, int(depth[-1]) if depth else None


def _code_qos(topic):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    q = messages.qos_profile(topic)
    return ('reliable' if q.reliability == ReliabilityPolicy.RELIABLE else 'best effort',
            'transient local' if q.durability == DurabilityPolicy.TRANSIENT_LOCAL
            else 'volatile', q.depth)


TOPIC_TABLES = all_tables(lambda heading, header: header[0] == 'topic' and 'type' in header)


def test_the_topic_tables_are_found():
    assert {doc.name for doc, *_ in TOPIC_TABLES} >= {'README.md', 'topics.md'}


@pytest.mark.parametrize('table', TOPIC_TABLES, ids=_id)
def test_topic_table_lists_every_topic_with_its_type_and_qos(table):
    _, _, header, rows = table
    column = {name: i for i, name in enumerate(header)}
    qos_column = next(i for name, i in column.items() if name.startswith('QoS'))
    listed = []
    for row in rows:
        topic = ticked(row[0])[0]
        listed.append(topic)
        assert topic in messages.TOPIC_TYPES, f'{topic} is not a contract topic'
        doc_type = ticked(row[column['type']])[0]
        assert doc_type.replace('/msg/', '/') == \
            messages.TOPIC_TYPES[topic].replace('/msg/', '/'), topic
        assert _qos_words(row[qos_column]) == _code_qos(topic), topic
    assert sorted(listed) == sorted(messages.TOPIC_TYPES)


@pytest.mark.parametrize('table', TOPIC_TABLES, ids=_id)
def test_topic_table_names_only_what_the_messages_carry(table):
    _, _, header, rows = table
    fields_column = next(i for i, name in enumerate(header) if name.startswith('fields'))
    for row in rows:
        topic = ticked(row[0])[0]
        names = names_on(topic) or []
        fields = message_fields(topic)
        for token in ticked(row[fields_column]):
            word = re.split(r'[\s\[.=]', token)[0]
            known = (word in fields or any(fnmatch.fnmatchcase(n, word) for n in names)
                     or word in messages.TOPIC_TYPES)
            assert known, f'{topic}: {token!r} is neither a field nor a name it carries'


NAME_TABLES = all_tables(lambda heading, header: header[0] == 'name'
                         and any(t in messages.TOPIC_TYPES for t in ticked(heading)))


def test_the_name_tables_are_found():
    assert len(NAME_TABLES) >= 2


@pytest.mark.parametrize('table', NAME_TABLES, ids=_id)
def test_name_table_lists_the_names_of_the_message_in_order(table):
    _, heading, header, rows = table
    topics = [t for t in ticked(heading) if names_on(t) is not None]
    tokens = []
    for row in rows:
        first = ticked(row[0])
        if len(first) == 2 and '..' in row[0]:      # `a11` .. `a62`: a range of names
            candidates = names_on(topics[0])
            first = candidates[candidates.index(first[0]):candidates.index(first[1]) + 1]
        tokens += first
    matching = [t for t in topics if names_on(t) == tokens]
    assert matching, f'{tokens} are the names of none of {topics}'
    if 'unit' in header:
        units = units_on(matching[0])
        for row in rows:
            name, unit = ticked(row[0])[0], row[header.index('unit')]
            if name in units and '`' not in unit and '(' not in unit:
                assert unit == units[name], name


FIELD_TABLES = all_tables(lambda heading, header: header[0] == 'field'
                          and any(t in messages.TOPIC_TYPES for t in ticked(heading)))


def test_the_field_tables_are_found():
    assert FIELD_TABLES


@pytest.mark.parametrize('table', FIELD_TABLES, ids=_id)
def test_field_table_covers_the_fields_of_the_message(table):
    _, heading, _, rows = table
    topic = next(t for t in ticked(heading) if t in messages.TOPIC_TYPES)
    message = messages.TOPIC_CLASSES[topic]()
    documented = set()
    for row in rows:
        for token in ticked(row[0]):
            value = message
            for part in token.split('.'):
                assert hasattr(value, part), f'{topic}: no field {token}'
                value = getattr(value, part)
            documented.add(token.split('.')[0])
            if token == 'header.frame_id' and topic == messages.IMU_TOPIC:
                assert ticked(row[1])[0] == messages.IMU_FRAME_ID
    assert documented == message_fields(topic)


# --- nodes: what they subscribe and publish ---------------------------------------------------
NODE_TABLES = all_tables(lambda heading, header: header[:2] == ['node', 'does'])

PROBE = r'''
import inspect, importlib, json, os, sys
import rclpy
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node
rclpy.init(args=['--ros-args'] + sys.argv[2:], signal_handler_options=SignalHandlerOptions.NO)
found = {}
def declared(node):
    out = {}
    for name, parameter in node._parameters.items():
        if name in ('use_sim_time', 'start_type_description_service'):   # rclpy's own
            continue
        d = node.describe_parameter(name)
        ranges = d.integer_range or d.floating_point_range
        out[name] = {'default': parameter.value if not isinstance(parameter.value, tuple)
                     else list(parameter.value),
                     'read_only': d.read_only, 'constraints': d.additional_constraints,
                     'range': [ranges[0].from_value, ranges[0].to_value] if ranges else None}
    return out
for name in json.loads(sys.argv[1]):
    module = importlib.import_module('reentry_id_ros.nodes.' + name)
    node_class = next(c for _, c in inspect.getmembers(module, inspect.isclass)
                      if issubclass(c, Node) and c.__module__ == module.__name__)
    node = node_class()
    found[name] = {'publishes': sorted(p.topic_name for p in node.publishers),
                   'subscribes': sorted(s.topic_name for s in node.subscriptions),
                   'parameters': declared(node)}
print(json.dumps(found), flush=True)
os._exit(0)
'''
#: Topics rclpy itself uses (parameter events, the log, /clock that the time source follows
#: with use_sim_time): not the node's own inputs and outputs.
_INFRASTRUCTURE = {'/parameter_events', '/rosout'}


def test_the_node_table_is_found():
    assert [doc.name for doc, *_ in NODE_TABLES] == ['nodes.md']


@pytest.fixture(scope='module')
def node_topics(tmp_path_factory):
    """{node: {'publishes': [...], 'subscribes': [...]}} of every node of the node table."""
    names = [ticked(row[0])[0] for _, _, _, rows in NODE_TABLES for row in rows]
    out = tmp_path_factory.mktemp('probe')
    with ros_domain() as (_, env):
        done = subprocess.run(
            [sys.executable, '-c', PROBE, json.dumps(names), '-p', 'warm_up:=false',
             '-p', f'output_dir:={out}', '-p', f'bag:={ROOT / "bags" / "sample_normal"}'],
            capture_output=True, text=True, timeout=120, env=env, cwd=out)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _topics_parameter(node):
    spec = next((s for s in importlib.import_module(f'reentry_id_ros.nodes.{node}').SPECS
                 if s.name == 'topics'), None)
    return set(spec.default) if spec is not None else set()


@pytest.mark.ros
@pytest.mark.parametrize('direction', ['in', 'out'])
def test_node_table_lists_what_each_node_subscribes_and_publishes(node_topics, direction):
    _, _, header, rows = NODE_TABLES[0]
    column = header.index(direction)
    for row in rows:
        node = ticked(row[0])[0]
        cell = row[column]
        expected = {t for t in ticked(cell) if t in messages.TOPIC_TYPES}
        assert all(not t.startswith('/') or t in messages.TOPIC_TYPES for t in ticked(cell)), \
            f'{node}: {cell}'
        if 'topics' in ticked(cell):             # "the topics of its `topics` parameter"
            expected |= _topics_parameter(node)
        code = node_topics[node]['subscribes' if direction == 'in' else 'publishes']
        code = set(code) - _INFRASTRUCTURE
        if direction == 'in':
            code.discard(messages.CLOCK_TOPIC)
        assert expected == code, f'{node} {direction}: doc {sorted(expected)}, code ' \
                                 f'{sorted(code)}'


# --- nodes: parameters --------------------------------------------------------------------------
def _node_module(heading):
    name = heading.split()[0].strip('`') if heading else ''
    try:
        return importlib.import_module(f'reentry_id_ros.nodes.{name}')
    except ImportError:
        return None


PARAMETER_TABLES = all_tables(lambda heading, header: header[0] == 'parameter')


def test_every_parameter_table_belongs_to_a_node():
    assert len(PARAMETER_TABLES) >= 4
    for doc, heading, _, _ in PARAMETER_TABLES:
        assert _node_module(heading) is not None, f'{doc.name}: {heading}'


def _number(text):
    """Evaluate a number of a doc: 2^31-1, 10^7, 1.5/7, 1e-4, 64 MiB."""
    text = text.strip()
    scale = 1
    for unit, factor in (('MiB', 2 ** 20), ('KiB', 2 ** 10)):
        if text.endswith(unit):
            text, scale = text[:-len(unit)].strip(), factor
    if not re.fullmatch(r'[\d.eE+\-*/^() ]+', text):
        raise ValueError(text)
    return eval(text.replace('^', '**'), {'__builtins__': {}}) * scale


def _range(cell):
    """Return (low, high) a range cell states, 'low .. high' (None if it states none)."""
    match = re.match(r'^\s*(\S+)\s*\.\.\s*(\S+(?:\s+[KM]iB)?)', cell)
    if not match:
        return None
    return _number(match.group(1)), _number(match.group(2))


def _choices(cell):
    """Return the values a cell lists ('a11..a62' stands for the 16 parameters)."""
    from reentry_id_ros.core.model.parameters import PARAMETER_NAMES
    plain = re.sub(r'\([^)]*\)', '', cell)
    words = [w.strip().strip('`') for w in plain.split(',') if w.strip()]
    return [n for w in words for n in (PARAMETER_NAMES if w == 'a11..a62' else [w])]


def _default_matches(text, default):
    text = text.strip().strip('`')
    if isinstance(default, bool):
        return text in ('true', 'false') and (text == 'true') == default
    if isinstance(default, (int, float)):
        return _number(text) == default
    if isinstance(default, str):
        return (text in ("''", '""') and default == '') or text == default
    if default and all(isinstance(d, str) and d in messages.TOPIC_TYPES for d in default):
        return sorted(_topic_of(w) or w for w in text.split(',')) == sorted(default)
    return yaml.safe_load(text) == list(default)


def _spec_range(spec):
    return None if spec.low is None and spec.high is None else (spec.low, spec.high)


@dataclass
class DeclaredSpec:
    """What a node that declares its parameters itself (no ``SPECS``) says of one."""

    name: str
    default: object
    low: object
    high: object
    choices: list
    read_only: bool


def _declared_specs(declared):
    """Return {name: DeclaredSpec} from the parameters a node declared (the probe's)."""
    out = {}
    for name, d in declared.items():
        low, high = d['range'] or (None, None)
        choices = re.match(r'(?:each )?one of: (.*)\.$', d['constraints'])
        choices = [c.strip() for c in choices.group(1).split(',')] if choices else None
        default = [] if d['default'] is None else d['default']
        out[name] = DeclaredSpec(name, default, low, high, choices, d['read_only'])
    return out


@pytest.mark.parametrize('table', PARAMETER_TABLES, ids=_id)
def test_parameter_table_matches_the_node_specs(table, request):
    doc, heading, header, rows = table
    module = _node_module(heading)
    if hasattr(module, 'SPECS'):
        specs = {s.name: s for s in module.SPECS}
    else:        # a node meant to be copied on its own (estimate_listener): built and asked
        node = heading.split()[0].strip('`')
        specs = _declared_specs(request.getfixturevalue('node_topics')[node]['parameters'])
    documented = []
    for row in rows:
        names = ticked(row[0])
        defaults = [d.strip() for d in row[1].split(',')] if len(names) > 1 else [row[1]]
        if len(defaults) == 1:
            defaults *= len(names)
        for name, default in zip(names, defaults):
            documented.append(name)
            assert name in specs, f'{heading}: no parameter {name}'
            spec = specs[name]
            assert _default_matches(default, spec.default), \
                f'{name}: doc default {default!r}, code {spec.default!r}'
            cell = row[2]
            reference = re.match(r"as the (\w+)'s", cell)
            if reference:              # "as the identifier's": that node's spec of that name
                other = {s.name: s for s in importlib.import_module(
                    f'reentry_id_ros.nodes.{reference.group(1)}').SPECS}[name]
                assert (_spec_range(other), other.choices) == (_spec_range(spec), spec.choices)
            elif spec.choices is not None or 'a11..a62' in cell:
                assert sorted(_choices(cell)) == sorted(spec.choices), name
            else:
                assert _range(cell) == _spec_range(spec), f'{name}: doc {cell!r}'
            notes = row[3] if len(row) > 3 else ''
            assert ('read-only' in notes) == spec.read_only, f'{name}: read-only?'
    assert sorted(documented) == sorted(specs), f'{doc.name}: {heading}'


# --- the command line ---------------------------------------------------------------------------
def _subparsers():
    from reentry_id_ros.commands.cli import build_parser
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def _options(parser):
    return {option: action for action in parser._actions for option in action.option_strings
            if option.startswith('--') and option != '--help'}


def _listed_options(rows):
    return [token.split()[0] for row in rows for token in ticked(row[0])
            if token.startswith('--')]


OPTION_TABLES = all_tables(lambda heading, header: header[0] == 'option')
CHOICE_TABLES = all_tables(lambda heading, header: header[0].startswith('`--'))


def _command_of(options):
    commands = [name for name, p in _subparsers().items() if set(options) <= set(_options(p))]
    assert len(commands) == 1, f'{options}: options of {commands or "no command"}'
    return commands[0]


def test_the_option_tables_are_found():
    assert OPTION_TABLES and CHOICE_TABLES


@pytest.mark.parametrize('table', OPTION_TABLES, ids=_id)
def test_option_table_matches_the_parser(table):
    _, _, header, rows = table
    options = _options(_subparsers()[_command_of(_listed_options(rows))])
    for row in rows:
        names = [t.split()[0] for t in ticked(row[0]) if t.startswith('--')]
        defaults = [d.strip() for d in row[1].split(',')] if len(names) > 1 else [row[1]]
        for name, default in zip(names, defaults * (len(names) // len(defaults))):
            action = options[name]
            if action.default is None or isinstance(action, argparse._StoreTrueAction):
                continue                # computed or a switch: the doc says it in words
            code = action.default
            code = ','.join(code) if isinstance(code, (tuple, list)) else str(code)
            text = default.strip('`').split(' (')[0].strip().strip('`')
            assert text == code or _number_or_none(text) == _number_or_none(code), \
                f'{name}: doc default {default!r}, code {code!r}'
        for name in names:
            choices = options[name].choices
            if choices is not None:     # the values the meaning names are choices
                for token in ticked(row[2] if len(row) > 2 else ''):
                    if re.fullmatch(r'\w+', token):
                        assert token in choices, f'{name}: {token!r} is not a choice'


def _number_or_none(text):
    try:
        return float(text)
    except ValueError:
        return None


def test_option_tables_cover_every_option_of_their_commands():
    by_command = {}
    for _, _, _, rows in OPTION_TABLES:
        listed = _listed_options(rows)
        by_command.setdefault(_command_of(listed), set()).update(listed)
    for command, listed in by_command.items():
        assert listed == set(_options(_subparsers()[command])), command


@pytest.mark.parametrize('table', CHOICE_TABLES, ids=_id)
def test_choice_table_lists_the_choices_of_its_option(table):
    _, _, header, rows = table
    option = ticked(header[0])[0]
    command = _command_of([option])
    action = _options(_subparsers()[command])[option]
    values = {ticked(row[0])[0].split()[0] for row in rows}
    assert values == set(action.choices)


# --- CSV files ----------------------------------------------------------------------------------
COLUMN_TABLES = all_tables(lambda heading, header: header[0] == 'column')


def _code_column_lists():
    from reentry_id_ros.campaign.runner import summary_columns
    from reentry_id_ros.io.estimates import estimate_columns, ESTIMATED_NAMES
    return {'estimates': (estimate_columns(True), ESTIMATED_NAMES),
            'campaign': (summary_columns(), ESTIMATED_NAMES)}


def _documented_columns(rows, names):
    columns = []
    for row in rows:
        for token in ticked(row[0]):
            if '<name>' in token:
                columns += [token.replace('<name>', n) for n in names]
            else:
                columns.append(token)
    return columns


def test_the_csv_tables_are_found():
    assert len(COLUMN_TABLES) >= 2


@pytest.mark.parametrize('table', COLUMN_TABLES, ids=_id)
def test_csv_table_lists_the_columns_the_code_writes_in_order(table):
    _, heading, _, rows = table
    candidates = {}
    for kind, (columns, names) in _code_column_lists().items():
        candidates[kind] = (_documented_columns(rows, names), columns)
    matching = [kind for kind, (doc, code) in candidates.items() if doc == code]
    assert matching, '\n'.join(f'{kind}: doc {doc}\n  code {code}'
                               for kind, (doc, code) in candidates.items())


# --- paths --------------------------------------------------------------------------------------
_REPOSITORY_FILES = None


def _files():
    global _REPOSITORY_FILES
    if _REPOSITORY_FILES is None:
        listed = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard'],
                                cwd=ROOT, capture_output=True, text=True)
        _REPOSITORY_FILES = [Path(p) for p in listed.stdout.split()] or [
            p.relative_to(ROOT) for p in ROOT.rglob('*') if '.venv' not in p.parts]
    return _REPOSITORY_FILES


PATH_TOKEN = re.compile(r'^[\w./+-]+(\.(py|md|yaml|xml|csv|png|txt|cfg)|/)$')


def _path_exists(token, doc):
    if '/' not in token.rstrip('/'):
        name = token.rstrip('/')
        return any(p.name == name or name in p.parts for p in _files()) or \
            (ROOT / name).exists()
    # the repository, the package, its core (docs/architecture.md's equation table is relative
    # to it, as it says), docs/, bags/
    for base in (ROOT, ROOT / 'reentry_id_ros', ROOT / 'reentry_id_ros' / 'core', ROOT / 'docs',
                 ROOT / 'bags', doc.parent):
        if (base / token).exists():
            return True
    return False


def test_every_path_named_in_a_table_exists():
    missing = []
    for doc, heading, _, rows in all_tables(lambda heading, header: True):
        for row in rows:
            for cell in row:
                for token in ticked(cell):
                    if not PATH_TOKEN.match(token) or token.startswith(('/', '.')) or \
                            re.search(r'[A-Z]{3,}', token):
                        continue
                    if not _path_exists(token, doc):
                        missing.append(f'{doc.name} ({heading[:30]}): {token}')
    assert not missing, '\n'.join(missing)
