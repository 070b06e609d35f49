"""Files in and out: output paths checked before a run and written atomically, the one strict
JSON writer, the number formatter of tables, where the shipped model and scenarios are, robot
logs (CSV, ROS 2 bags) and ``[parameters]`` tables as TOML.

May import: the standard library, numpy, ``errors``. Nothing of the physics.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.io.exact_json import decode as decode
    from ddwmr_twin.io.exact_json import encode as encode
    from ddwmr_twin.io.format import format_number as format_number
    from ddwmr_twin.io.json_out import dumps as dumps
    from ddwmr_twin.io.json_out import jsonable as jsonable
    from ddwmr_twin.io.json_out import write_json as write_json
    from ddwmr_twin.io.log_bag import BagTopics as BagTopics
    from ddwmr_twin.io.log_bag import read_bag_log as read_bag_log
    from ddwmr_twin.io.log_bag import write_bag_log as write_bag_log
    from ddwmr_twin.io.log_csv import read_csv_log as read_csv_log
    from ddwmr_twin.io.log_csv import write_csv_log as write_csv_log
    from ddwmr_twin.io.log_files import read_log as read_log
    from ddwmr_twin.io.outputs import atomic_path as atomic_path
    from ddwmr_twin.io.outputs import atomic_write_text as atomic_write_text
    from ddwmr_twin.io.outputs import check_output_dir as check_output_dir
    from ddwmr_twin.io.outputs import check_output_file as check_output_file
    from ddwmr_twin.io.params_toml import parameters_toml as parameters_toml
    from ddwmr_twin.io.params_toml import read_parameters_file as read_parameters_file
    from ddwmr_twin.io.params_toml import write_parameters_toml as write_parameters_toml
    from ddwmr_twin.io.resources import model_path as model_path
    from ddwmr_twin.io.resources import scenario_dir as scenario_dir
    from ddwmr_twin.io.robot_log import RobotLog as RobotLog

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
