"""Learned retargeter: a small torch MLP from hand keypoints to one hand's 6 actuator commands.

Input: what the retargeting objective reads (`targets.py`): per finger (thumb first), the
wrist-frame vector from its root keypoint (thumb CMC, finger MCP) to its tip divided by the
finger's summed bone length (scale-free, length <= 1), flattened (15). The map from these to
commands is the optimisation retargeter's whatever the palm's shape, so keypoints from another
hand model (a detector's) stay in its domain. Output: closure in [0, 1] per actuator (sigmoid),
mapped to ctrl by the hand's ranges, so commands can never leave their range. Trained on poses
of the authored human-hand model and on their perturbed finger vectors, labelled by the
optimisation retargeter (`train.py`). Weights are safetensors (no pickle) with the hand name,
layer sizes and input size in the metadata, loaded offline.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tcidm_core.errors import CheckpointError, MissingDependencyError, ShapeError
from tcidm_core.hands import human
from tcidm_core.hands.robot_hand import RobotHand

FEATURES = 15
HIDDEN = (256, 256)
SMALL_BATCH = 256


def features(kp_wrist: np.ndarray) -> np.ndarray:
    """(N, 21, 3) wrist-frame keypoints (m) -> (N, 15) scale-free finger vectors (root -> tip
    over the finger's bone length; thumb, index .. pinky)."""
    kp = np.asarray(kp_wrist, dtype=np.float64)
    if kp.ndim == 2:
        kp = kp[None]
    if kp.shape[1:] != (human.N_KEYPOINTS, 3):
        raise ShapeError(f"hand keypoints: expected (N, 21, 3), got {kp.shape}")
    vec = kp[:, human.TIP_IDS] - kp[:, human.ROOT_IDS]
    length = np.maximum(human.chain_lengths(kp), 1e-6)[..., None]
    return (vec / length).reshape(kp.shape[0], FEATURES)


def _torch():  # type: ignore[no-untyped-def]
    try:
        import torch
    except ImportError:
        raise MissingDependencyError(
            "the learned retargeter needs torch: install the 'learn' extra (pip install tcidm[learn])"
        ) from None
    return torch


def build_mlp(n_out: int, hidden: tuple[int, ...] = HIDDEN):  # type: ignore[no-untyped-def]
    torch = _torch()
    layers: list = []
    width = FEATURES
    for h in hidden:
        layers += [torch.nn.Linear(width, h), torch.nn.SiLU()]
        width = h
    layers += [torch.nn.Linear(width, n_out), torch.nn.Sigmoid()]
    return torch.nn.Sequential(*layers)


def save_weights(net, path: Path, hand: str, hidden: tuple[int, ...]) -> None:  # type: ignore[no-untyped-def]
    from safetensors.torch import save_file

    state = {k: v.detach().contiguous().to(_torch().float32) for k, v in net.state_dict().items()}
    meta = {"hand": hand, "hidden": ",".join(str(h) for h in hidden), "features": str(FEATURES)}
    path.parent.mkdir(parents=True, exist_ok=True)
    save_file(state, str(path), metadata=meta)


class LearnedRetargeter:
    """Keypoints (wrist frame) -> actuator ctrl (rad), batched on CPU."""

    kind = "learned"

    def __init__(self, hand: RobotHand, weights: Path) -> None:
        torch = _torch()
        from safetensors import safe_open

        self.hand = hand
        weights = Path(weights)
        if not weights.is_file():
            raise CheckpointError(
                f"{hand.name}: learned retargeter weights not found: {weights} "
                f"(train them with `tcidm train retargeter --hand {hand.name}`)"
            )
        try:
            with safe_open(str(weights), framework="pt") as f:
                meta = f.metadata() or {}
                state = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118
        except Exception as exc:  # safetensors raises its own error types
            raise CheckpointError(f"{weights}: not a safetensors file ({exc})") from None
        if meta.get("hand") != hand.name:
            raise CheckpointError(
                f"{weights}: weights are for hand {meta.get('hand')!r}, not {hand.name!r}"
            )
        if meta.get("features") != str(FEATURES):
            raise CheckpointError(
                f"{weights}: weights read {meta.get('features')} input features, this retargeter "
                f"{FEATURES} (retrain them with `tcidm train retargeter --hand {hand.name}`)"
            )
        hidden = tuple(int(h) for h in meta.get("hidden", "").split(",") if h)
        self.net = build_mlp(hand.n_actuators, hidden)
        try:
            self.net.load_state_dict(state)
        except RuntimeError as exc:
            raise CheckpointError(f"{weights}: layers do not match ({exc})") from None
        self.net.eval()
        self._torch = torch

    def closure(self, kp_wrist: np.ndarray) -> np.ndarray:
        torch = self._torch
        x = torch.from_numpy(features(kp_wrist).astype(np.float32))
        # A few poses are latency-bound: intra-op threads only add synchronisation there.
        threads = torch.get_num_threads()
        if x.shape[0] < SMALL_BATCH and threads > 1:
            torch.set_num_threads(1)
        try:
            with torch.inference_mode():
                return self.net(x).numpy().astype(np.float64)
        finally:
            if torch.get_num_threads() != threads:
                torch.set_num_threads(threads)

    def __call__(self, kp_wrist: np.ndarray, warm_start: bool = True) -> np.ndarray:
        """(N, 21, 3) -> (N, 6) ctrl (rad), always within the actuator ranges."""
        return self.hand.ctrl_from_closure(self.closure(kp_wrist))
