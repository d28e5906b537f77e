"""Read a Meshcat static page back: its commands, objects and the recording.

StaticHtml embeds each Meshcat command as a msgpack blob in a data URI; this
decodes them with the msgpack package (independent of Drake) so tests can
compare what the page will play with the states it was made from.
"""

from __future__ import annotations

import base64
import re

import msgpack
import numpy as np

_BLOB = re.compile(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"')


def commands(page: str) -> list[dict]:
    return [msgpack.unpackb(base64.b64decode(blob)) for blob in _BLOB.findall(page)]


def tracks(page: str) -> tuple[float, dict[str, dict[str, list]]]:
    """The recording's fps and {path: {track name: [(frame, value), ...]}}."""
    [animation] = [c for c in commands(page) if c["type"] == "set_animation"]
    fps = {a["clip"]["fps"] for a in animation["animations"]}
    assert len(fps) == 1
    out = {}
    for entry in animation["animations"]:
        out[entry["path"]] = {t["name"]: [(k["time"], k["value"]) for k in t["keys"]]
                              for t in entry["clip"]["tracks"]}
    return fps.pop(), out


def objects(page: str) -> dict[str, dict]:
    """{path: set_object command} of every object the page creates."""
    return {c["path"]: c for c in commands(page) if c["type"] == "set_object"}


def fixed_transforms(page: str) -> dict[str, np.ndarray]:
    """{path: 4 x 4} of every transform set outside the recording (last one wins)."""
    return {c["path"]: np.array(c["matrix"]).reshape(4, 4).T
            for c in commands(page) if c["type"] == "set_transform"}


def quaternion_matrix(q) -> np.ndarray:
    """Rotation of a three.js quaternion (x, y, z, w), by the textbook formula."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def pose_at(track: dict[str, list], frame: int) -> np.ndarray:
    """4 x 4 pose that a node's position and quaternion tracks give at ``frame``."""
    position = dict(track[".position"])[frame]
    rotation = quaternion_matrix(dict(track[".quaternion"])[frame])
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


def float32_array(value) -> np.ndarray:
    """A geometry's vertex array: msgpack extension 23 holds little-endian float32."""
    assert isinstance(value, msgpack.ExtType) and value.code == 23
    return np.frombuffer(value.data, dtype="<f4").astype(float)
