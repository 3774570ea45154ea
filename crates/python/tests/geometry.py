"""Geometry the tests compare with, written with NumPy alone."""

import numpy as np


def diagonal(vertices: np.ndarray) -> float:
    """Length of the bounding-box diagonal: the scale of every geometric tolerance."""
    return float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))


def rotation(axis, angle: float) -> np.ndarray:
    """The 3 × 3 rotation by `angle` radians about `axis` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed enclosed volume of a closed mesh (divergence theorem)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
