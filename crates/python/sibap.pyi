"""SIB (skeletal-animation container) files from Python.

Decode, validate and encode SIB files and read ASF/AMC, BVH and MPEG-4 BAP motion
files, on the Rust reference implementation (sibap). See docs/bindings-python.md.
"""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str
"""The library version, e.g. ``"0.2.0"``."""
SPEC_VERSION: str
"""The SIB specification version implemented, e.g. ``"SIB 1.1"``."""
MODES: Tuple[str, ...]
"""The encoder modes ``encode`` takes: ``("predictive", "improved", "paper")``."""

Data = Union[bytes, bytearray, memoryview, str, "os.PathLike[str]"]
"""A SIB file: its bytes (any buffer), or its path."""
FrameRateLike = Union[int, float, str, Tuple[int, int]]
"""120, 29.97, ``"30000/1001"`` or ``(30000, 1001)``."""

class SibError(ValueError):
    """A SIB file was rejected: ``str(e)`` is ``"CODE at byte N: message"``."""

    code: str
    """The spec's error-code name (section 9), e.g. ``"BAD_CRC"``."""
    offset: int
    """Absolute byte offset in the file of the field at fault."""
    message: str
    """The explanation."""
    def __init__(self, code: str, offset: int, message: str) -> None: ...

class Issue(TypedDict):
    severity: str
    """``"error"``, ``"warning"`` or ``"info"``."""
    code: str
    """A spec error-code name for errors, ``W_...`` / ``I_...`` otherwise."""
    offset: int
    message: str

class Report(TypedDict):
    validator: str
    spec: str
    file_size: int
    valid: bool
    errors: int
    warnings: int
    infos: int
    summary: Optional[Dict[str, Any]]
    issues: List[Issue]

class Header(TypedDict):
    version: str
    profile: int
    index_bits: int
    frame_rate: Tuple[int, int]
    fps: float
    frame_count: int
    source_dofs: int
    coded_dofs: int
    fdf: int
    segment_frames: int
    column_order: List[int]
    initial_pose: List[float]

class MotionDict(TypedDict):
    name: str
    frame_rate: Tuple[int, int]
    fps: float
    frames: npt.NDArray[np.float32]
    """Shape (frames, dofs)."""
    dof_names: List[str]
    bap_ids: Optional[List[int]]
    skeleton: Optional[Dict[str, Any]]
    """``convention``, ``joints`` (``name``, ``parent``, ``offset``, ``axis``,
    ``axis_order``, ``channels``, ``end_site``), ``cm_per_unit``, ``degrees``."""

def decode(data: Data) -> npt.NDArray[np.float32]:
    """Decode a whole SIB file into a float32 array of shape (frame_count, source_dofs).

    ``data`` is the file's bytes or its path, SIB 1.x or compact (SIB 1.5: a file
    beginning with ``8A 53 49 63`` is decoded as compact). The values are bit-exact (spec 7.1),
    frame after frame in source DOF order. Raises ``SibError`` for an invalid file,
    ``OSError`` when a path cannot be read, ``TypeError`` for another kind of object.
    """

def read_header(data: Data) -> Header:
    """Read and validate only the file's header (a compact file: read whole). Raises ``SibError``."""

def validate(data: Data) -> Report:
    """Check a file against every rule of the spec; the report as a dict.

    A compact file (SIB 1.5) is checked through its expansion, offsets mapped back to
    its bytes; its report also has ``container`` (``"compact"``) and
    ``expansion_bytes`` (None when it does not expand). Never raises for an invalid file: ``report["valid"]`` is False and
    ``report["issues"]`` says what is wrong, each issue with its code and byte offset.
    """

def read_motion(path: Union[str, "os.PathLike[str]"], asf: Optional[Union[str, "os.PathLike[str]"]] = None, fps: Optional[FrameRateLike] = None) -> MotionDict:
    """Read an ``.amc`` (with its ``.asf``: ``asf`` or the one beside it), ``.bvh`` or
    ``.bap`` motion file: frames, DOF names and skeleton. Raises ``ValueError``."""

def encode(
    array: npt.ArrayLike,
    fps: FrameRateLike,
    skeleton: Optional[Dict[str, Any]] = None,
    max_def_cm: Optional[float] = None,
    mode: str = "predictive",
    *,
    max_error_cm: Optional[float] = None,
    max_ratio: Optional[float] = None,
    dof_names: Optional[Sequence[str]] = None,
    bap_ids: Optional[Sequence[int]] = None,
    segment_frames: Optional[int] = None,
    fdf: Optional[int] = None,
    k: Optional[float] = None,
    anchor_every: Optional[int] = None,
) -> bytes:
    """Encode a (frames, dofs) motion into SIB bytes with the reference encoder.

    ``mode``: ``"predictive"`` (SIB 1.1, default; goal ``max_def_cm``, default 2, or
    ``max_error_cm``), ``"improved"`` or ``"paper"`` (SIB 1.0 BAP-Indexing/Sparsing;
    goal ``max_def_cm``, ``max_error_cm`` or ``max_ratio``, default ``max_ratio=1``;
    or fixed ``fdf`` and ``segment_frames``; ``k``: the sparsing coefficient, 0 for
    none). ``skeleton``: as ``read_motion`` gives
    it; errors are then joint positions in cm. Raises ``ValueError``.
    """
