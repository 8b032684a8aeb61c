"""The catalogue of bad inputs (docs/bad_input.md): each kind, how it is made, and its command.

A case is a function that damages a copy of a valid input in `ctx.inputs` and returns the
`tcidm` command line that must refuse it. `tests/test_bad_input_catalogue.py` runs every case
through the CLI, checks exit code 2, one line on stderr, nothing written, and the message
against docs/bad_input.md (which it writes from the same run with TCIDM_WRITE_BAD_INPUT_DOCS=1).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

SEVEN = "[0, -0.785, 0, -2.356, 0, 1.571, 0.785]"


@dataclass
class Ctx:
    """Where a case builds its input (`inputs`) and where the command may write (`out`)."""

    inputs: Path
    out: Path
    bundle_dir: Path
    plan_json: dict[str, Any]
    joint_plan: dict[str, np.ndarray]
    toml_text: str

    # ---------------------------------------------------------------- bundle
    def bundle(self, **meta_changes: Any) -> Path:
        """A copy of the valid bundle with top-level meta.json keys changed (None deletes)."""
        folder = self.inputs / "bundle"
        if not folder.exists():
            shutil.copytree(self.bundle_dir, folder)
        if meta_changes:
            self.edit_meta(lambda m: _apply(m, meta_changes))
        return folder

    def edit_meta(self, change: Callable[[dict[str, Any]], None]) -> None:
        path = self.inputs / "bundle" / "meta.json"
        meta = json.loads(path.read_text())
        change(meta)
        path.write_text(json.dumps(meta, allow_nan=True))

    def meta(self) -> dict[str, Any]:
        return json.loads((self.bundle_dir / "meta.json").read_text())

    def run_bundle(self, folder: Path | None = None) -> list[str]:
        folder = folder or self.inputs / "bundle"
        return ["run", str(folder), "--embodiment", "franka_2f85", "--out", str(self.out)]

    # ---------------------------------------------------------------- ToolPlan
    def tool_plan(self, change: Callable[[dict[str, Any]], None] | None = None) -> Path:
        plan = json.loads(json.dumps(self.plan_json))
        if change is not None:
            change(plan)
        path = self.inputs / "tool_plan.json"
        path.write_text(json.dumps(plan, allow_nan=True))
        return path

    def run_plan(self, path: Path | None = None, *extra: str) -> list[str]:
        path = path or self.inputs / "tool_plan.json"
        return ["run", str(path), "--embodiment", "franka_2f85", "--out", str(self.out), *extra]

    # ---------------------------------------------------------------- JointPlan
    def joint_plan_file(self, **changes: Any) -> Path:
        arrays = dict(self.joint_plan)
        for key, value in changes.items():
            if value is None:
                arrays.pop(key)
            else:
                arrays[key] = value
        path = self.inputs / "joint_plan.npz"
        np.savez(path, **arrays)  # type: ignore[arg-type]
        return path

    def replay(self, path: Path) -> list[str]:
        return ["replay", str(path), "--embodiment", "franka_2f85", "--out", str(self.out)]

    # ---------------------------------------------------------------- TOML, melody
    def config(self, text: str) -> list[str]:
        path = self.inputs / "robot.toml"
        path.write_text(text)
        self.tool_plan()
        return self.run_plan(None, "--config", str(path))

    def melody(self, text: str | bytes) -> list[str]:
        path = self.inputs / "melody.txt"
        path.write_bytes(text.encode() if isinstance(text, str) else text)
        return ["demo", "xylophone", "--melody", str(path), "--out", str(self.out)]


def _apply(meta: dict[str, Any], changes: dict[str, Any]) -> None:
    for key, value in changes.items():
        if value is None:
            meta.pop(key, None)
        else:
            meta[key] = value


@dataclass(frozen=True)
class Case:
    id: str
    loader: str
    what: str
    make: Callable[[Ctx], list[str]]


CASES: list[Case] = []


def case(
    loader: str, what: str
) -> Callable[[Callable[[Ctx], list[str]]], Callable[[Ctx], list[str]]]:
    def register(make: Callable[[Ctx], list[str]]) -> Callable[[Ctx], list[str]]:
        CASES.append(Case(make.__name__, loader, what, make))
        return make

    return register


# ================================================================ plan bundle (tcidm run BUNDLE)
@case("bundle", "the bundle folder does not exist")
def bundle_missing(c: Ctx) -> list[str]:
    return c.run_bundle(c.inputs / "no_such_bundle")


@case("bundle", "bundle files but no meta.json")
def meta_missing(c: Ctx) -> list[str]:
    (c.bundle() / "meta.json").unlink()
    return c.run_bundle()


@case("bundle", "meta.json is not JSON")
def meta_not_json(c: Ctx) -> list[str]:
    (c.bundle() / "meta.json").write_text("{not json")
    return c.run_bundle()


@case("bundle", "meta.json is not UTF-8 text")
def meta_not_utf8(c: Ctx) -> list[str]:
    (c.bundle() / "meta.json").write_bytes(b'{"fps": 30, "\xff\xfe": 1}')
    return c.run_bundle()


@case("bundle", "meta.json is a JSON list, not an object")
def meta_not_object(c: Ctx) -> list[str]:
    (c.bundle() / "meta.json").write_text("[30, 128, 96]")
    return c.run_bundle()


@case("bundle", "a required key (fps) is missing")
def meta_missing_key(c: Ctx) -> list[str]:
    c.bundle(fps=None)
    return c.run_bundle()


@case("bundle", "a misspelt key (q_0)")
def meta_unknown_key(c: Ctx) -> list[str]:
    c.bundle(q_0=[0.0] * 7)
    return c.run_bundle()


@case("bundle", "fps is NaN")
def fps_nan(c: Ctx) -> list[str]:
    c.bundle(fps=float("nan"))
    return c.run_bundle()


@case("bundle", "fps is a string")
def fps_string(c: Ctx) -> list[str]:
    c.bundle(fps="30")
    return c.run_bundle()


@case("bundle", "camera width is not a whole number of pixels")
def camera_width_fraction(c: Ctx) -> list[str]:
    c.bundle()
    c.edit_meta(lambda m: m["camera"].update(width=128.5))
    return c.run_bundle()


@case("bundle", "camera K is 2x3")
def camera_k_shape(c: Ctx) -> list[str]:
    c.bundle()
    c.edit_meta(lambda m: m["camera"].update(K=m["camera"]["K"][:2]))
    return c.run_bundle()


@case("bundle", "camera K has a negative focal length")
def camera_k_negative(c: Ctx) -> list[str]:
    c.bundle()
    c.edit_meta(lambda m: m["camera"]["K"][0].__setitem__(0, -100.0))
    return c.run_bundle()


@case("bundle", "T_base_camera is scaled (not rigid)")
def camera_pose_not_rigid(c: Ctx) -> list[str]:
    c.bundle()
    T = np.array(c.meta()["camera"]["T_base_camera"])
    T[:3, :3] *= 1.1
    c.edit_meta(lambda m: m["camera"].update(T_base_camera=T.tolist()))
    return c.run_bundle()


@case("bundle", "the embodiment is not registered")
def embodiment_unknown(c: Ctx) -> list[str]:
    c.bundle(embodiment="t1000")
    return c.run_bundle()


@case("bundle", "the embodiment is a number")
def embodiment_not_string(c: Ctx) -> list[str]:
    c.bundle(embodiment=5)
    return c.run_bundle()


@case("bundle", "joint_names is a string")
def joint_names_not_list(c: Ctx) -> list[str]:
    c.bundle(joint_names="panda_joint1")
    return c.run_bundle()


@case("bundle", "joint_names of another robot")
def joint_names_other_robot(c: Ctx) -> list[str]:
    c.bundle(joint_names=[f"ur5_joint{k}" for k in range(1, 8)])
    return c.run_bundle()


@case("bundle", "q0 has 3 values for 7 joint names")
def q0_length(c: Ctx) -> list[str]:
    c.bundle(q0=[0.0, 0.1, 0.2])
    return c.run_bundle()


@case("bundle", "q0 outside the joint ranges (9 rad on every joint)")
def q0_out_of_range(c: Ctx) -> list[str]:
    c.bundle(q0=[9.0] * 7)
    return c.run_bundle()


@case("bundle", "q0 holds NaN")
def q0_nan(c: Ctx) -> list[str]:
    c.bundle(q0=[0.0, float("nan"), 0.0, -2.356, 0.0, 1.571, 0.785])
    return c.run_bundle()


@case("bundle", "q0 holds strings")
def q0_strings(c: Ctx) -> list[str]:
    c.bundle(q0=["0", "-0.785", "0", "-2.356", "0", "1.571", "0.785"])
    return c.run_bundle()


@case("bundle", "T_base_tcp0 2 cm from the forward kinematics of q0")
def tcp0_inconsistent_with_q0(c: Ctx) -> list[str]:
    T = np.array(c.meta()["T_base_tcp0"])
    T[2, 3] += 0.02
    c.bundle(T_base_tcp0=T.tolist())
    return c.run_bundle()


@case("bundle", "T_base_tcp0 turned 5 deg from the forward kinematics of q0")
def tcp0_rotated_from_q0(c: Ctx) -> list[str]:
    T = np.array(c.meta()["T_base_tcp0"])
    a = np.deg2rad(5.0)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    T[:3, :3] = T[:3, :3] @ Rz
    c.bundle(T_base_tcp0=T.tolist())
    return c.run_bundle()


@case("bundle", "T_base_tcp0's last row is not [0, 0, 0, 1]")
def tcp0_last_row(c: Ctx) -> list[str]:
    T = np.array(c.meta()["T_base_tcp0"])
    T[3, 0] = 0.5
    c.bundle(T_base_tcp0=T.tolist())
    return c.run_bundle()


@case("bundle", "T_base_tcp0 keyed by a tool the robot does not have")
def tcp0_unknown_tool(c: Ctx) -> list[str]:
    c.bundle(T_base_tcp0={"mallet": c.meta()["T_base_tcp0"]})
    return c.run_bundle()


@case("bundle", "effector0 aperture is a word")
def effector0_aperture_word(c: Ctx) -> list[str]:
    c.bundle(effector0={"gripper": {"aperture": "wide"}})
    return c.run_bundle()


@case("bundle", "effector0 aperture above 1")
def effector0_aperture_range(c: Ctx) -> list[str]:
    c.bundle(effector0={"aperture": 1.7})
    return c.run_bundle()


@case("bundle", "relative_kind is not depth or disparity")
def relative_kind_unknown(c: Ctx) -> list[str]:
    c.bundle(relative_kind="inverse")
    return c.run_bundle()


@case("bundle", "camera_poses for 2 of 3 frames")
def camera_poses_count(c: Ctx) -> list[str]:
    c.bundle(camera_poses=[np.eye(4).tolist()] * 2)
    return c.run_bundle()


@case("bundle", "instruction is a number")
def instruction_not_text(c: Ctx) -> list[str]:
    c.bundle(instruction=42)
    return c.run_bundle()


@case("bundle", "no video.mp4 and no frames/")
def video_missing(c: Ctx) -> list[str]:
    (c.bundle() / "video.mp4").unlink()
    return c.run_bundle()


@case("bundle", "video.mp4 is not a video")
def video_garbage(c: Ctx) -> list[str]:
    (c.bundle() / "video.mp4").write_bytes(b"\x00" * 1000)
    return c.run_bundle()


@case("bundle", "frames/ holds no PNG")
def video_zero_frames(c: Ctx) -> list[str]:
    folder = c.bundle()
    (folder / "video.mp4").unlink()
    (folder / "frames").mkdir()
    return c.run_bundle()


@case("bundle", "the video is not the camera's size")
def video_size_mismatch(c: Ctx) -> list[str]:
    c.bundle()
    c.edit_meta(lambda m: m["camera"].update(width=640))
    return c.run_bundle()


@case("bundle", "depth0.npy missing (and no depth0.png)")
def depth0_missing(c: Ctx) -> list[str]:
    (c.bundle() / "depth0.npy").unlink()
    return c.run_bundle()


@case("bundle", "depth0.npy in millimetres")
def depth0_millimetres(c: Ctx) -> list[str]:
    np.save(c.bundle() / "depth0.npy", np.full((96, 128), 1500.0, np.float32))
    return c.run_bundle()


@case("bundle", "depth0.npy of integers")
def depth0_integers(c: Ctx) -> list[str]:
    folder = c.bundle()
    np.save(folder / "depth0.npy", np.ones((96, 128), np.int32))
    return c.run_bundle()


@case("bundle", "depth0.npy of the wrong size")
def depth0_shape(c: Ctx) -> list[str]:
    np.save(c.bundle() / "depth0.npy", np.ones((10, 10), np.float32))
    return c.run_bundle()


@case("bundle", "depth0.npy all zero")
def depth0_no_valid_pixel(c: Ctx) -> list[str]:
    np.save(c.bundle() / "depth0.npy", np.zeros((96, 128), np.float32))
    return c.run_bundle()


@case("bundle", "depth0.npy truncated")
def depth0_truncated(c: Ctx) -> list[str]:
    path = c.bundle() / "depth0.npy"
    path.write_bytes(path.read_bytes()[:100])
    return c.run_bundle()


@case("bundle", "depth0.npy holds a pickle")
def depth0_pickle(c: Ctx) -> list[str]:
    np.save(c.bundle() / "depth0.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    return c.run_bundle()


@case("bundle", "depth/ has a map fewer than the video's frames")
def depth_maps_count(c: Ctx) -> list[str]:
    (c.bundle() / "depth" / "000002.npy").unlink()
    return c.run_bundle()


@case("bundle", "a relative depth map all NaN")
def depth_map_no_valid_pixel(c: Ctx) -> list[str]:
    np.save(c.bundle() / "depth" / "000001.npy", np.full((96, 128), np.nan, np.float32))
    return c.run_bundle()


@case("bundle", "a relative depth map with a garbled header")
def depth_map_garbled(c: Ctx) -> list[str]:
    path = c.bundle() / "depth" / "000001.npy"
    path.write_bytes(path.read_bytes().replace(b"'descr'", b"{descr'", 1))
    return c.run_bundle()


# ================================================================ ToolPlan JSON (tcidm run PLAN)
@case("tool_plan", "the plan file does not exist")
def plan_missing(c: Ctx) -> list[str]:
    return c.run_plan(c.inputs / "nothing.json")


@case("tool_plan", "not JSON")
def plan_not_json(c: Ctx) -> list[str]:
    path = c.inputs / "tool_plan.json"
    path.write_text('{"fps": 30, "times": [0, 0.03')
    return c.run_plan(path)


@case("tool_plan", "keys missing")
def plan_missing_keys(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p.pop("tools")))


@case("tool_plan", "times not increasing")
def plan_times_not_increasing(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p["times"].__setitem__(2, 0.01)))


@case("tool_plan", "a time is NaN")
def plan_times_nan(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p["times"].__setitem__(1, float("nan"))))


@case("tool_plan", "fps is infinite")
def plan_fps_inf(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p.update(fps=float("inf"))))


@case("tool_plan", "a rotation scaled by 1.01")
def plan_rotation(c: Ctx) -> list[str]:
    def scale(p: dict[str, Any]) -> None:
        T = np.array(p["tools"][0]["T_base_tcp"])
        T[1, :3, :3] *= 1.01
        p["tools"][0]["T_base_tcp"] = T.tolist()

    return c.run_plan(c.tool_plan(scale))


@case("tool_plan", "a pose that is 4x3")
def plan_pose_shape(c: Ctx) -> list[str]:
    def cut(p: dict[str, Any]) -> None:
        p["tools"][0]["T_base_tcp"] = [[row[:3] for row in T] for T in p["tools"][0]["T_base_tcp"]]

    return c.run_plan(c.tool_plan(cut))


@case("tool_plan", "valid holds strings")
def plan_valid_strings(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p["tools"][0].update(valid=["yes"] * 4)))


@case("tool_plan", "an unknown frame status")
def plan_status_unknown(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p["tools"][0]["status"].__setitem__(1, "guessed")))


@case("tool_plan", "an aperture above 1")
def plan_aperture_range(c: Ctx) -> list[str]:
    return c.run_plan(
        c.tool_plan(lambda p: p["tools"][0]["effector"]["aperture"].__setitem__(0, 1.5))
    )


@case("tool_plan", "a tool the robot has no arm for")
def plan_unknown_tool(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(lambda p: p["tools"][0].update(name="mallet")))


@case("tool_plan", "--q0 is not JSON")
def q0_arg_not_json(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--q0", "[0, 1")


@case("tool_plan", "--q0 outside the joint ranges")
def q0_arg_out_of_range(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--q0", json.dumps([9.0] * 7))


# ================================================================ JointPlan NPZ (tcidm replay)
@case("joint_plan", "not an .npz file")
def joint_plan_garbage(c: Ctx) -> list[str]:
    path = c.inputs / "joint_plan.npz"
    path.write_bytes(b"PK\x03\x04 not really a zip")
    return c.replay(path)


@case("joint_plan", "a single .npy array under the .npz name")
def joint_plan_npy(c: Ctx) -> list[str]:
    path = c.inputs / "joint_plan.npz"
    with path.open("wb") as f:
        np.save(f, c.joint_plan["q"])
    return c.replay(path)


@case("joint_plan", "an empty file")
def joint_plan_empty(c: Ctx) -> list[str]:
    path = c.inputs / "joint_plan.npz"
    path.write_bytes(b"")
    return c.replay(path)


@case("joint_plan", "a zip whose members are marked encrypted")
def joint_plan_encrypted(c: Ctx) -> list[str]:
    path = c.joint_plan_file()
    data = bytearray(path.read_bytes())
    at = data.find(b"PK\x01\x02")  # each central-directory entry: flag bits at +8
    while at >= 0:
        data[at + 8] |= 0x01
        at = data.find(b"PK\x01\x02", at + 4)
    path.write_bytes(bytes(data))
    return c.replay(path)


@case("joint_plan", "the q array missing")
def joint_plan_missing_array(c: Ctx) -> list[str]:
    return c.replay(c.joint_plan_file(q=None))


@case("joint_plan", "times not increasing")
def joint_plan_times(c: Ctx) -> list[str]:
    return c.replay(c.joint_plan_file(times=c.joint_plan["times"][::-1].copy()))


@case("joint_plan", "q of a waypoint outside the joint ranges")
def joint_plan_q_range(c: Ctx) -> list[str]:
    q = c.joint_plan["q"].copy()
    q[2, 3] = 1.0  # panda_joint4 is in [-3.07, -0.07]
    return c.replay(c.joint_plan_file(q=q))


@case("joint_plan", "joints of another robot")
def joint_plan_other_joints(c: Ctx) -> list[str]:
    names = np.array([f"ur5_joint{k}" for k in range(1, 8)])
    return c.replay(c.joint_plan_file(joint_names=names))


@case("joint_plan", "joint_names as one string, not an array")
def joint_plan_names_scalar(c: Ctx) -> list[str]:
    return c.replay(c.joint_plan_file(joint_names=np.array("panda_joint1")))


@case("joint_plan", "reachable as floats")
def joint_plan_reachable_floats(c: Ctx) -> list[str]:
    return c.replay(c.joint_plan_file(reachable=np.ones(len(c.joint_plan["times"]))))


# ================================================================ embodiment TOML (--config)
@case("toml", "not TOML")
def toml_invalid(c: Ctx) -> list[str]:
    return c.config(c.toml_text.replace("pos_tol_m = 0.001", "pos_tol_m = 0.001 0.002"))


@case("toml", "an unknown table")
def toml_unknown_table(c: Ctx) -> list[str]:
    return c.config(c.toml_text + "\n[ikk]\nbackend = 'placo'\n")


@case("toml", "[ik] pos_tol_m = nan")
def toml_nan(c: Ctx) -> list[str]:
    return c.config(c.toml_text.replace("pos_tol_m = 0.001", "pos_tol_m = nan"))


@case("toml", "[sim] timestep_s = inf")
def toml_inf(c: Ctx) -> list[str]:
    return c.config(c.toml_text.replace("timestep_s = 0.002", "timestep_s = inf"))


@case("toml", "[mount] yaw_deg a string")
def toml_mount_type(c: Ctx) -> list[str]:
    return c.config(c.toml_text.replace("yaw_deg = -45.0", 'yaw_deg = "-45"'))


@case("toml", "[limits.arm] with 6 accelerations for 7 joints")
def toml_limits_count(c: Ctx) -> list[str]:
    return c.config(c.toml_text.replace("[15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]", "[15, 7.5]"))


@case("toml", "a config for another embodiment")
def toml_other_embodiment(c: Ctx) -> list[str]:
    return c.config(c.toml_text.replace('name = "franka_2f85"', 'name = "ur5_dual_mallets"'))


@case("toml", "the config file does not exist")
def toml_missing(c: Ctx) -> list[str]:
    c.tool_plan()
    return c.run_plan(None, "--config", str(c.inputs / "none.toml"))


# ================================================================ --set KEY=VALUE
@case("set", "no '='")
def set_no_equals(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "ik.backend")


@case("set", "an empty key segment")
def set_empty_segment(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "ik..backend=placo")


@case("set", "a misspelt key")
def set_unknown_key(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "ik.backendd=placo")


@case("set", "a value that is not one of the options")
def set_bad_value(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "ik.backend=ikfast")


@case("set", "NaN for a number")
def set_nan(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "mount.offset_m=nan")


@case("set", "a key below a value")
def set_below_value(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "ik.backend.name=placo")


@case("set", "a key naming code to import")
def set_code(c: Ctx) -> list[str]:
    return c.run_plan(c.tool_plan(), "--set", "embodiment.plugin=os")


# ================================================================ melody (tcidm demo xylophone)
@case("melody", "the melody file does not exist")
def melody_missing(c: Ctx) -> list[str]:
    return ["demo", "xylophone", "--melody", str(c.inputs / "none.txt"), "--out", str(c.out)]


@case("melody", "notes out of time order")
def melody_out_of_order(c: Ctx) -> list[str]:
    return c.melody("tempo 120\n0 L C5\n2 R G5\n1 L D5\n")


@case("melody", "one hand twice on one beat")
def melody_same_beat(c: Ctx) -> list[str]:
    return c.melody("tempo 120\n0 L C5\n0 L D5\n")


@case("melody", "no tempo line")
def melody_no_tempo(c: Ctx) -> list[str]:
    return c.melody("0 L C5\n")


@case("melody", "tempo nan")
def melody_tempo_nan(c: Ctx) -> list[str]:
    return c.melody("tempo nan\n0 L C5\n")


@case("melody", "a bar the xylophone lacks")
def melody_bad_bar(c: Ctx) -> list[str]:
    return c.melody("tempo 120\n0 L H9\n")


@case("melody", "a hand that is neither L nor R")
def melody_bad_hand(c: Ctx) -> list[str]:
    return c.melody("tempo 120\n0 X C5\n")


@case("melody", "a negative beat")
def melody_negative_beat(c: Ctx) -> list[str]:
    return c.melody("tempo 120\n-1 L C5\n")


@case("melody", "not UTF-8 text")
def melody_not_utf8(c: Ctx) -> list[str]:
    return c.melody(b"tempo 120\n0 L C5 \xff\n")
