"""reentry_id_ros: in-flight aerodynamic identification of the Winged-Cone reentry vehicle."""
