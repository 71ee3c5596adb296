"""The hostile-input corpus: malformed robot files and abusive study files.

``python tests/data/make_malformed.py`` writes ``tests/data/malformed_robots/`` and
``tests/data/malformed_limits/`` from the tables below; ``tests/test_abuse.py`` checks that the
committed files are current and that ``workbench validate`` answers each with exit code 2 and
one line per problem containing every expected text, under a memory limit and a timeout.

Robot files are mutations of the bundled ``robots/orthoglide.toml`` (a text substitution that
must match, so a change of the file format shows up as a failed generation, not as a silently
valid corpus). Each entry: name -> (bytes, [expected texts]).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent
ROBOT = (ROOT / "robots" / "orthoglide.toml").read_text(encoding="utf-8")


def sub(old: str, new: str, text: str = ROBOT) -> str:
    if old not in text:
        raise SystemExit(f"make_malformed: {old!r} not found in robots/orthoglide.toml")
    return text.replace(old, new, 1)


def _robots() -> dict[str, tuple[bytes, list[str]]]:
    R = ROBOT
    u = lambda s: s.encode("utf-8")  # noqa: E731
    deep = "[" * 20000 + "]" * 20000
    return {
        "binary": (bytes(range(256)) * 4, ["not a text file"]),
        "utf16": (R.encode("utf-16"), ["UTF-16 text; save it as UTF-8"]),
        "utf32": (R.encode("utf-32"), ["UTF-32 text"]),
        "latin1": (sub('name = "Orthoglide"', 'name = "Orthoglidé"').encode("latin-1"),
                   ["not UTF-8 text (byte 0xe9 on line 9)"]),
        "nul_byte": (u(R[:200]) + b"\x00" + u(R[200:]), ["not a text file (a NUL byte"]),
        "nested_arrays_20000": (u(R + f"\nextra = {deep}\n"), ["nested more than 24 deep"]),
        "nested_tables_20000": (u(R + "\nextra = " + "{a = " * 20000 + "1" + "}" * 20000 + "\n"),
                                ["nested more than 24 deep"]),
        "deep_headers": (u(R + "\n[" + ".".join(["t"] * 5000) + "]\nx = 1\n"),
                         ["nested more than 24 deep"]),
        "nested_value_30": (u(sub("phi2a = [-80, 80]", "phi2a = " + "[" * 30 + "]" * 30)),
                            ["nested more than 24 deep"]),
        "syntax": (u(sub("l4a = 0.31", "l4a = = 0.31")), ["invalid TOML"]),
        "empty": (b"", ["schema_version: missing"]),
        "l4a_1e300": (u(sub("l4a = 0.31", "l4a = 1e300")),
                      ["geometry.l4a: expected a length of at most 100 m"]),
        "l4a_1e-300": (u(sub("l4a = 0.31", "l4a = 1e-300")),
                       ["geometry.l4a: expected 0 or a length of at least 1e-06 m"]),
        "l4b_nan": (u(sub("l4b = 0.31", "l4b = nan")), ["geometry.l4b: expected a finite number"]),
        "l4c_inf": (u(sub("l4c = 0.31", "l4c = inf")), ["geometry.l4c: expected a finite number"]),
        "l4a_huge_integer": (u(sub("l4a = 0.31", "l4a = " + "9" * 40)),
                             ["geometry.l4a: expected an integer that fits in 64 bits"]),
        "schema_version_huge": (u(sub("schema_version = 2", "schema_version = " + "1" * 30)),
                                ["schema_version: expected an integer that fits in 64 bits"]),
        "rail_origin_1e300": (u(sub("rail_origin = [-0.01, 0.0, 0.0]",
                                    "rail_origin = [-1e300, 0.0, 0.0]")),
                              ["the home pose (0, 0, 0) m is not a regular reachable pose"]),
        "width_1e300": (u(sub("parallelogram_width = 0.08", "parallelogram_width = 1e300")),
                        ["geometry.parallelogram_width: expected a length of at most"]),
        "stroke_1e300": (u(sub("q1 = [0.171, 0.439]", "q1 = [-1e300, 1e300]")),
                         ["actuators.q1: expected a stroke end of at most 100 m"]),
        "stroke_max_1e300": (u(sub("q2 = [0.171, 0.439]", "q2 = [0.171, 1e300]")),
                             ["actuators.q2: expected a stroke end"]),
        "stroke_misses_home": (u(sub("q1 = [0.171, 0.439]", "q1 = [0.5, 0.6]")),
                               ["actuators: the home pose (0, 0, 0) m is not a regular reachable "
                                "pose: an actuator is outside its stroke there"]),
        "reaches_nothing": (u(sub("q3 = [0.171, 0.439]", "q3 = [5.0, 6.0]")),
                            ["the home pose (0, 0, 0) m is not a regular reachable pose"]),
        "joint_limits_miss_home": (u(sub("phi3a = [-80, 80]", "phi3a = [10, 20]")),
                                   ["joint_limits: the home pose (0, 0, 0) m is not a regular "
                                    "reachable pose: a passive joint is outside its limits"]),
        "joint_limits_1e6": (u(sub("phi2b = [-80, 80]", "phi2b = [-1e6, 1e6]")),
                             ["joint_limits.phi2b: expected limits within [-360, 360] degrees"]),
        "legs_too_short": (u(sub("l4a = 0.31", "l4a = 0.001")),
                           ["the home pose (0, 0, 0) m is not a regular reachable pose"]),
        "mass_1e308": (u(sub("mass = 0.8", "mass = 1e308")),
                       ["bodies.slider_a.mass: expected a mass of at most 100000 kg"]),
        "mass_negative": (u(sub("mass = 0.8", "mass = -1.0")), ["bodies.slider_a.mass"]),
        "inertia_1e308": (u(sub("inertia = [8.533e-4, 1.0933e-3, 1.0933e-3, 0.0, 0.0, 0.0]",
                                "inertia = [1e308, 1e308, 1e308, 1e308, 1e308, 1e308]")),
                          ["bodies.slider_a.inertia: expected entries of at most 100000 kg m^2"]),
        "inertia_not_psd": (u(sub("inertia = [8.533e-4, 1.0933e-3, 1.0933e-3, 0.0, 0.0, 0.0]",
                                  "inertia = [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]")),
                            ["bodies.slider_a.inertia: expected a physical inertia tensor"]),
        "inertia_triangle": (u(sub("inertia = [8.533e-4, 1.0933e-3, 1.0933e-3, 0.0, 0.0, 0.0]",
                                   "inertia = [1e-3, 1e-3, 3e-3, 0.0, 0.0, 0.0]")),
                             ["bodies.slider_a.inertia: expected a physical inertia tensor"]),
        "inertia_triangle_tiny": (u(sub("inertia = [8.533e-4, 1.0933e-3, 1.0933e-3, 0.0, 0.0, 0.0]",
                                        "inertia = [1e-300, 1e-300, 3e-300, 0.0, 0.0, 0.0]")),
                                  ["bodies.slider_a.inertia: expected a physical inertia tensor: "
                                   "principal moments"]),
        "inertia_negative_tiny": (u(sub("inertia = [8.533e-4, 1.0933e-3, 1.0933e-3, 0.0, 0.0, 0.0]",
                                        "inertia = [-1e-200, 1e-200, 1e-200, 0.0, 0.0, 0.0]")),
                                  ["bodies.slider_a.inertia: expected a physical inertia tensor"]),
        "com_1e300": (u(sub("com = [0.0, 0.0, 0.0]", "com = [1e300, 0.0, 0.0]")),
                      ["bodies.slider_a.com: expected coordinates of at most 100 m"]),
        "long_string": (u(sub('name = "Orthoglide"', 'name = "' + "x" * 20000 + '"')),
                        ["name: string of 20000 characters (at most 10000)"]),
        "rtl_override_key": (u(sub("[geometry]", '[geometry]\n"evil\u202ekey" = 1')),
                             ["geometry.evil\\u202ekey: unknown key"]),
        "escape_in_kind": (u(sub('kind = ["PRPaR", "PRPaR", "PRPaR"]', 'kind = "x\\u001b[31mred"')),
                           ["kind:", "\\x1b[31mred"]),
        "unknown_keys_20000": (u(sub("[geometry]", "[geometry]\n" + "".join(
            f"k{i} = {i}\n" for i in range(20000)))), ["geometry.k0: unknown key",
                                                       "... and 19950 more problems"]),
        "kind_number": (u(sub('kind = ["PRPaR", "PRPaR", "PRPaR"]', "kind = 1e300")),
                        ["kind: expected the list of the 3 legs' types"]),
        "geometry_array": (u(sub("[geometry]\n", "geometry = [1, 2]\n[geometry_x]\n")),
                           ["geometry"]),
    }


def _studies() -> dict[str, tuple[str, list[str]]]:
    head = 'schema_version = 1\nname = "abuse"\n\n[[robots]]\nkey = "og"\nrobot = "orthoglide"\n\n'
    traj = "[analyses.trajectory]\n"
    mem = "the run would need about"
    tim = "the run would take about"
    raise_m = "raise the limit with --max-memory or [limits] max_memory"
    raise_t = "raise the limit with --max-time or [limits] max_time"
    return {
        "samples_1e9": (head + traj + "samples = 1_000_000_000\n",
                        ["analyses.trajectory.samples: " + mem, raise_m]),
        "time_step_1e-12": (head + traj + "time_step = 1e-12\n",
                            ["analyses.trajectory.time_step: " + mem]),
        "time_step_1e-300": (head + traj + "time_step = 1e-300\n",
                             ["analyses.trajectory.time_step: " + mem]),
        "duration_1e300": (head + traj + "duration = 1e300\n",
                           ["analyses.trajectory.time_step: " + mem]),
        "tiny_velocity_limit": (head + traj + "max_actuator_velocity = 1e-12\n",
                                ["analyses.trajectory.time_step: " + mem]),
        "samples_huge_integer": (head + traj + "samples = " + "9" * 30 + "\n",
                                 ["analyses.trajectory.samples: expected an integer that fits"]),
        "workspace_step_1e-6": (head + "[analyses.workspace]\nstep = 1e-6\n",
                                ["analyses.workspace.step: " + mem]),
        "workspace_step_1e-3": (head + "[analyses.workspace]\nstep = 0.001\n",
                                ["analyses.workspace.step: " + mem]),
        "workspace_box_1e300": (head + "[analyses.workspace]\nbox = [[-1e300, 1e300], [-1e300, "
                                "1e300], [-1e300, 1e300]]\n", ["analyses.workspace.step: " + mem]),
        "workspace_step_nan": (head + "[analyses.workspace]\nstep = nan\n",
                               ["analyses.workspace.step: expected a finite number"]),
        "maps_resolution_max": (head + "[analyses.maps]\nresolution = 2001\ngrid_resolution = 0\n",
                                ["analyses.maps.resolution: " + mem]),
        "maps_grid_max": (head + "[analyses.maps]\ngrid_resolution = 201\n",
                          ["analyses.maps.grid_resolution: " + mem]),
        "maps_grid_401": (head + "[analyses.maps]\ngrid_resolution = 401\n",
                          ["analyses.maps.grid_resolution: expected an integer >= 0 and <= 201"]),
        "pybullet_time_step_1e-9": (head + traj + "[analyses.dynamics]\n[analyses.pybullet]\n"
                                    "time_step = 1e-9\n", ["analyses.pybullet.time_step: " + tim,
                                                           raise_t]),
        "pybullet_image_100000": (head + traj + "[analyses.dynamics]\n[analyses.pybullet]\n"
                                  "image_width = 100000\nimage_height = 100000\n",
                                  ["analyses.pybullet.image_width: expected an integer in px >= 1 "
                                   "and <= 8192, got 100000",
                                   "analyses.pybullet.image_height: expected an integer in px >= 1 "
                                   "and <= 8192, got 100000"]),
        "pybullet_iterations_1e9": (head + traj + "[analyses.dynamics]\n[analyses.pybullet]\n"
                                    "solver_iterations = 1_000_000_000\n",
                                    ["analyses.pybullet.time_step: " + tim]),
        "pinocchio_max_iter_1e9": (head + traj + "[analyses.dynamics]\n[analyses.pinocchio]\n"
                                   "max_iter = 1_000_000_000\n",
                                   ["analyses.pinocchio.max_iter: " + tim]),
        "limits_1kB": (head + traj + "[limits]\nmax_memory = 1000\n",
                       [mem, "more than the limit of 1 kB (set by limits.max_memory)"]),
        "limits_negative": (head + traj + "[limits]\nmax_memory = -1\n",
                            ["limits.max_memory: expected a positive"]),
        "limits_unknown_key": (head + "[limits]\nmax_gpus = 8\n", ["limits.max_gpus: unknown key"]),
        "waypoint_1e300": (head + traj + "waypoints = [[0.0, 0.0, 0.0], [1e300, 0.0, 0.0]]\n",
                           ["analyses.trajectory.waypoints[1]: point [1e+300, 0, 0] m is not "
                            "reachable"]),
        "override_l4a_1e300": (head.replace('robot = "orthoglide"\n', 'robot = "orthoglide"\n'
                                            '[robots.overrides.geometry]\nl4a = 1e300\n'),
                               ["robots[0].overrides.geometry.l4a: expected a length of at most"]),
        "override_inertia_1e308": (head.replace('robot = "orthoglide"\n', 'robot = "orthoglide"\n'
                                                '[robots.overrides.bodies.platform]\n'
                                                'inertia = [1e308, 1e308, 1e308, 1e308, 1e308, '
                                                '1e308]\n'),
                                   ["robots[0].overrides.bodies.platform.inertia: expected "
                                    "entries of at most"]),
        "unknown_keys_20000": ("".join(f"key{i} = {i}\n" for i in range(20000)) + head,
                               ["key0: unknown key", "... and 19950 more problems"]),
        "long_value_in_message": (head + "[analyses.workspace]\nstep = \"" + "y" * 9000 + "\"\n",
                                  ["analyses.workspace.step: expected a positive length in "
                                   "metres, got 'yyyy", "'... (9000 characters)"]),
        "rtl_override_value": (head + "[analyses.trajectory]\nlaw = \"quin\u202etic\"\n",
                               ["analyses.trajectory.law: expected one of", "quin\\u202etic"]),
        "nested_arrays_20000": (head + "x = " + "[" * 20000 + "]" * 20000 + "\n",
                                ["nested more than 24 deep (line 8)"]),
        "deep_headers": (head + "[" + ".".join(["t"] * 5000) + "]\nx = 1\n",
                         ["nested more than 24 deep"]),
        "string_20000": (head.replace('name = "abuse"', 'name = "' + "z" * 20000 + '"'),
                         ["name: string of 20000 characters"]),
    }


def robot_cases():
    return _robots()


def study_cases():
    return {k: (v.encode("utf-8"), e) for k, (v, e) in _studies().items()}


def write(folder: Path, cases) -> None:
    folder.mkdir(exist_ok=True)
    for old in folder.glob("*.toml"):
        old.unlink()
    for name, (data, _) in cases.items():
        (folder / f"{name}.toml").write_bytes(data)


if __name__ == "__main__":
    write(DATA / "malformed_robots", robot_cases())
    write(DATA / "malformed_limits", study_cases())
    print(f"{len(robot_cases())} robot files, {len(study_cases())} study files", file=sys.stderr)
