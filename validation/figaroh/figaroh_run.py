"""Run FIGAROH's geometric calibration of TIAGo on one motion-capture session.

Usage: python figaroh_run.py URDF TRAINING.csv MODEL OUT.json
MODEL is FIGAROH's `calibration_level`: joint_offset or full_params.

Writes the identified parameters (FIGAROH's names and values), the fit RMS and
the wall time of the fit. The world frame and the marker point are unknown
(known_baseframe and known_tipframe False), the marker body's position is measured
(as in FIGAROH's TIAGo configurations), and the cost is FIGAROH's default one.
"""

import json
import logging
import os
import sys
import tempfile
import time
import warnings

import yaml

CONFIG = {
    "robot": {"name": "tiago"},
    "tasks": {
        "calibration": {
            "enabled": True,
            "parameters": {
                "calibration_level": None,
                "include_non_geometric": False,
                "outlier_threshold": 0.05,
            },
            "kinematics": {
                "base_frame": "base_footprint",
                "tool_frame": "wrist_ft_tool_link",
            },
            "joints": {
                "active_joints": ["torso_lift_joint"]
                + [f"arm_{k}_joint" for k in range(1, 8)]
            },
            "measurements": {
                "markers": [
                    {
                        "name": "gripper_body",
                        "reference_joint": "arm_7_joint",
                        "measurable_dof": [True, True, True, False, False, False],
                    }
                ]
            },
            "data": {"source_file": None, "number_of_samples": 0},
        }
    },
}


def calibrate(urdf, data, level):
    """FIGAROH's calibration object after `solve`, and the wall time of the fit."""
    from figaroh.calibration.base_calibration import BaseCalibration
    from figaroh.tools.load_robot import load_robot

    config = json.loads(json.dumps(CONFIG))
    task = config["tasks"]["calibration"]
    task["parameters"]["calibration_level"] = level
    task["data"]["source_file"] = os.path.abspath(data)
    with tempfile.NamedTemporaryFile("w", suffix=".yaml", delete=False) as f:
        yaml.safe_dump(config, f)
        path = f.name
    # package://example-robot-data/... meshes resolve under the install's share/
    share = urdf[: urdf.rfind("/example-robot-data/")] if "/example-robot-data/" in urdf else None
    robot = load_robot(urdf, package_dirs=share, load_by_urdf=True)
    start = time.perf_counter()
    calib = BaseCalibration(robot, path)
    calib.calib_config["known_baseframe"] = False
    calib.calib_config["known_tipframe"] = False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Using default cost function"
        calib.initialize()
        calib.solve(enable_logging=False)
    elapsed = time.perf_counter() - start
    os.unlink(path)
    return calib, elapsed


def main():
    urdf, data, level, out = sys.argv[1:5]
    logging.disable(logging.WARNING)
    calib, elapsed = calibrate(urdf, data, level)
    names = list(calib.calib_config["param_name"])
    values = [float(v) for v in calib.var_]
    json.dump(
        {
            "model": level,
            "data": os.path.basename(data),
            "parameters": dict(zip(names, values)),
            "fit_rmse_m": float(calib.evaluation_metrics.get("rmse", float("nan"))),
            "outliers": [int(i) for i in calib.outlier_indices],
            "seconds": elapsed,
        },
        open(out, "w"),
        indent=1,
    )


if __name__ == "__main__":
    main()
