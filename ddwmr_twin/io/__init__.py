"""Files in and out: output paths checked before a run and written atomically, the one strict
JSON writer, the number formatter of tables, where the shipped model and scenarios are, robot
logs (CSV, ROS 2 bags) and ``[parameters]`` tables as TOML.

May import: the standard library, numpy, ``errors``. Nothing of the physics.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "outputs": ("check_output_file", "check_output_dir", "atomic_path", "atomic_write_text"),
    "json_out": ("jsonable", "dumps", "write_json"),
    "exact_json": ("encode", "decode"),
    "format": ("format_number",),
    "resources": ("model_path", "scenario_dir"),
    "robot_log": ("RobotLog",),
    "log_files": ("read_log",),
    "log_csv": ("read_csv_log", "write_csv_log"),
    "log_bag": ("BagTopics", "read_bag_log", "write_bag_log"),
    "params_toml": ("read_parameters_file", "write_parameters_toml", "parameters_toml"),
})
