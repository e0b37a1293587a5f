"""Foxglove scene pieces as JSON text: link poses along a path, rotations as quaternions,
and the SceneEntity templates of the arm, the push arrow and the curves (a ``%s`` left in each
for the message's timestamp body)."""
from __future__ import annotations

import json
from typing import Callable, Iterable, Sequence

import numpy as np

BASE_FRAME = "base"
TOOL_FRAME = "tool"


def quat_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w), w >= 0, of rotation matrices (..., 3, 3) (Shepperd)."""
    R = np.asarray(R, dtype=np.float64)
    shape = R.shape[:-2]
    m = R.reshape(-1, 3, 3)
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    tr = m00 + m11 + m22
    pick = np.argmax(np.stack([m00, m11, m22, tr], axis=1), axis=1)
    q = np.empty((m.shape[0], 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        for case in range(4):
            i = pick == case
            if not i.any():
                continue
            a = m[i]
            if case == 3:
                s = 2.0 * np.sqrt(np.maximum(1.0 + tr[i], 0.0))
                q[i] = np.stack([(a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s,
                                 (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s], axis=1)
            elif case == 0:
                s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2], 0.0))
                q[i] = np.stack([0.25 * s, (a[:, 0, 1] + a[:, 1, 0]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s,
                                 (a[:, 2, 1] - a[:, 1, 2]) / s], axis=1)
            elif case == 1:
                s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2], 0.0))
                q[i] = np.stack([(a[:, 0, 1] + a[:, 1, 0]) / s, 0.25 * s, (a[:, 1, 2] + a[:, 2, 1]) / s,
                                 (a[:, 0, 2] - a[:, 2, 0]) / s], axis=1)
            else:
                s = 2.0 * np.sqrt(np.maximum(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1], 0.0))
                q[i] = np.stack([(a[:, 0, 2] + a[:, 2, 0]) / s, (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s,
                                 (a[:, 1, 0] - a[:, 0, 1]) / s], axis=1)
        q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1.0
    return q.reshape(shape + (4,))



def default_link_transforms() -> Callable:
    """cycle_runner.robot.link_transforms: (arm, q (M, n)) -> (M, n, 4, 4) link poses in base."""
    from . import robot
    fn = getattr(robot, "link_transforms", None)
    if fn is None:
        raise RuntimeError("cycle_runner.robot.link_transforms is not available yet; "
                           "pass link_transforms=... to write_cycle")
    return fn


def base_frames(link_transforms: Callable, arm, q: np.ndarray) -> np.ndarray:
    """(M, n, 4, 4) poses of frames link1..linkn in base for each row of q (M, n)."""
    if q.shape[0] == 0:
        return np.zeros((0, q.shape[1], 4, 4))
    n = q.shape[1]
    try:                            # robot.link_transforms takes a path (M, n) at once
        T = np.asarray(link_transforms(arm, q), dtype=np.float64)
        if T.shape == (q.shape[0], n, 4, 4):
            return T
    except (TypeError, ValueError, IndexError):
        pass                        # a one-configuration function: call it row by row
    out = np.empty((q.shape[0], n, 4, 4))
    for k, qk in enumerate(q):
        T = np.asarray(link_transforms(arm, qk), dtype=np.float64)
        if T.shape != (n, 4, 4):
            raise ValueError(f"link_transforms(arm, q) returned shape {T.shape}, expected ({n}, 4, 4)")
        out[k] = T
    return out


def relative_transforms(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parent -> child translation (M, n, 3) and rotation (M, n, 3, 3) along base -> link1 -> ..."""
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Rrel = R.copy()
    prel = p.copy()
    Rp_T = np.swapaxes(R[:, :-1], -1, -2)                     # R_{i-1}^T
    Rrel[:, 1:] = Rp_T @ R[:, 1:]
    prel[:, 1:] = np.einsum("mijk,mik->mij", Rp_T, p[:, 1:] - p[:, :-1])
    return prel, Rrel


# Links as 8 mm lines, joints as 16 mm spheres: thin beside the 10 cm curve the camera frames.
LINK_THICKNESS = 0.008
JOINT_SIZE = 0.016
# The push arrow: cyan, a hue no link, axis or curve of the scene uses.
CONTACT_COLOR = (0.1, 0.85, 0.95)
LINK_COLORS = ((0.25, 0.55, 0.95), (0.95, 0.55, 0.2), (0.3, 0.8, 0.45), (0.85, 0.3, 0.75),
           (0.9, 0.8, 0.25), (0.4, 0.8, 0.9), (0.7, 0.7, 0.7))


def color(rgb, a=1.0) -> str:
    return '{"r":%r,"g":%r,"b":%r,"a":%r}' % (float(rgb[0]), float(rgb[1]), float(rgb[2]), float(a))


_POSE_ID = '{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}'
_EMPTY_PRIMS = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")


def entity(frame_id: str, eid: str, frame_locked: bool, **prims: str) -> str:
    """SceneEntity JSON with a ``%s`` left for the timestamp body; prims: name -> JSON list text."""
    parts = ['{"timestamp":{%s},"frame_id":' + json.dumps(frame_id) + ',"id":' + json.dumps(eid),
             ',"lifetime":{"sec":0,"nsec":0},"frame_locked":' + ("true" if frame_locked else "false"),
             ',"metadata":[]']
    for p in _EMPTY_PRIMS:
        parts.append(',"%s":%s' % (p, prims.get(p, "[]").replace("%", "%%")))
    parts.append("}")
    return "".join(parts)


def line(points: Iterable[Sequence[float]], rgb, thickness: float, loop=False, *,
         pixels: bool = False, alpha: float = 1.0) -> str:
    """A LinePrimitive: a line strip (or loop) through points (m, the entity's frame),
    ``thickness`` m, or screen pixels with ``pixels`` (Foxglove's scale_invariant: the same width
    at any camera distance)."""
    pts = ",".join('{"x":%r,"y":%r,"z":%r}' % tuple(float(v) for v in p) for p in points)
    return ('{"type":%d,"pose":%s,"thickness":%r,"scale_invariant":%s,"points":[%s],"color":%s,'
            '"colors":[],"indices":[]}' % (1 if loop else 0, _POSE_ID, float(thickness),
                                           "true" if pixels else "false", pts, color(rgb, alpha)))


def sphere(p, size: float, rgb) -> str:
    return ('{"pose":{"position":{"x":%r,"y":%r,"z":%r},"orientation":{"x":0,"y":0,"z":0,"w":1}},'
            '"size":{"x":%r,"y":%r,"z":%r},"color":%s}'
            % (float(p[0]), float(p[1]), float(p[2]), size, size, size, color(rgb)))


def links_update(arm, T0: np.ndarray, tool_point: np.ndarray) -> str:
    """The /scene/links SceneUpdate template (one %s per entity for the timestamp body).

    Link i is drawn in frame link{i}, frame-locked, as the DH polyline from frame i-1's origin
    along z_{i-1} by d_i, then along x_i by a_i to frame i's origin. In frame i these points do
    not depend on q (standard DH), so the entities are constant and only follow /tf. They are
    computed from link_transforms at one configuration T0 (n, 4, 4).
    """
    n = T0.shape[0]
    ents = []
    dh = np.asarray(arm.dh, dtype=np.float64)
    for i in range(n):
        Tp = np.eye(4) if i == 0 else T0[i - 1]
        inv_i = np.linalg.inv(T0[i])
        d = float(dh[i, 2])
        pts = [(inv_i @ Tp @ np.array([0.0, 0.0, z, 1.0]))[:3] for z in (0.0, d)] + [np.zeros(3)]
        rgb = LINK_COLORS[i % len(LINK_COLORS)]
        ents.append(entity(f"link{i + 1}", f"link{i + 1}", True,
                           lines="[" + line(pts, rgb, LINK_THICKNESS) + "]",
                           spheres="[" + sphere(pts[0], JOINT_SIZE, (0.2, 0.2, 0.2)) + "]"))
    tp = np.asarray(tool_point, dtype=np.float64)
    # the tool point: small and dark, so it hides little of the curves around it and takes no
    # curve's colour
    ents.append(entity(TOOL_FRAME, TOOL_FRAME, True,
                       lines="[" + line([-tp, np.zeros(3)], (0.6, 0.6, 0.6), 0.006) + "]",
                       spheres="[" + sphere(np.zeros(3), 0.008, (0.15, 0.15, 0.15)) + "]"))
    return '{"deletions":[],"entities":[' + ",".join(ents) + "]}"



def camera_state(points: np.ndarray, *, phi_deg: float = 45.0, theta_offset_deg: float | None = None,
                 fovy_deg: float = 45.0, aspect: float = 0.68, margin: float = 1.15) -> dict:
    """The Foxglove 3D panel's cameraState that frames the bounding box of ``points`` (M, 3) m,
    base frame (the curve and the tool on it), seen from polar angle ``phi_deg`` (0: from above)
    and azimuth ``theta_offset_deg``; by default from the side away from the arm's base (the
    origin), th = atan2(-c_x, -c_y) for the box centre c, so the links lie behind the curve
    (-90: from +x, for a curve ahead of the base along x).

    Foxglove places the camera at target + d (-sin(phi) sin(th), -sin(phi) cos(th), cos(phi)),
    th = thetaOffset, screen up u = (cos(phi) sin(th), cos(phi) cos(th), sin(phi)), right
    r = f x u, f the view direction. A box corner p is inside the view when its offsets from
    the box centre c along r and u are at most tan(fov/2) times its depth d - (p - c).b, b the
    unit vector towards the camera:
        d = margin * max over corners of max(|(p-c).r| / tan(fovx/2), |(p-c).u| / tan(fovy/2)) + (p-c).b
    with tan(fovx/2) = aspect tan(fovy/2), aspect = width / height of the panel (0.68: the
    shipped per-cycle layout's 3D panel in a 1600 x 1000 window).
    """
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c = 0.5 * (lo + hi)
    if theta_offset_deg is None:
        theta_offset_deg = float(np.round(np.degrees(np.arctan2(-c[0], -c[1])), 1)) if np.hypot(c[0], c[1]) > 1e-9 else -90.0
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - c
    ph, th = np.radians(phi_deg), np.radians(theta_offset_deg)
    b = np.array([-np.sin(ph) * np.sin(th), -np.sin(ph) * np.cos(th), np.cos(ph)])
    u = np.array([np.cos(ph) * np.sin(th), np.cos(ph) * np.cos(th), np.sin(ph)])
    r = np.cross(-b, u)
    ty = np.tan(np.radians(fovy_deg) / 2)
    tx = aspect * ty
    need = np.maximum(np.abs(corners @ r) / tx, np.abs(corners @ u) / ty) * margin + corners @ b
    distance = float(max(need.max(), 1e-3))
    return {"perspective": True, "distance": round(distance, 4), "phi": float(phi_deg),
            "thetaOffset": float(theta_offset_deg), "targetOffset": [round(float(v), 4) for v in c],
            "target": [0, 0, 0], "targetOrientation": [0, 0, 0, 1], "fovy": float(fovy_deg),
            "near": 0.01, "far": 50}


def layout_with_camera(layout: dict, points: np.ndarray) -> dict:
    """A copy of a Foxglove layout (its JSON as a dict) whose 3D panels' cameras frame
    ``points`` (M, 3) m (camera_state)."""
    out = json.loads(json.dumps(layout))
    for pid, cfg in out["configById"].items():
        if pid.startswith("3D!"):
            cfg["cameraState"] = camera_state(points)
    return out
