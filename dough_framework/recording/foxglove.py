"""Frames as Foxglove's well-known protobuf messages (what Foxglove and Rerun display).

Encoders turn numpy images, intrinsics, extrinsics and clouds into ``foxglove.*``
messages; decoders turn them back and raise ``ValueError`` (with what is wrong) on a
message that does not describe what it claims. Colour travels as ``rgb8`` (frames are
BGR in memory), depth as ``16UC1`` in the sensor's depth units.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf import descriptor_pb2
from google.protobuf.descriptor import FileDescriptor
from google.protobuf.message import Message

from dough_framework.types import CameraIntrinsics, FloatArray, UInt8Array, UInt16Array

BASE_FRAME = "wx250s/base_link"
CAMERA_FRAME = "camera_color_optical_frame"

#: Every protobuf message class a recording uses, by its schema name.
SCHEMAS: dict[str, type[Message]] = {
    cls.DESCRIPTOR.full_name: cls
    for cls in (RawImage, CameraCalibration, FrameTransform, PointCloud)
}

_FLOAT_TYPES: dict[np.dtype[Any], Any] = {
    np.dtype(np.float32): PackedElementField.FLOAT32,
    np.dtype(np.float64): PackedElementField.FLOAT64,
}


def file_descriptor_set(cls: type[Message]) -> bytes:
    """The serialized ``FileDescriptorSet`` of ``cls`` and its imports (MCAP schema data)."""
    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(cls.DESCRIPTOR.file)
    return fds.SerializeToString()


def color_image(image_bgr: UInt8Array, stamp_ns: int) -> tuple[RawImage, UInt8Array]:
    """A BGR ``(H, W, 3) uint8`` image as an ``rgb8`` RawImage without its data, and
    the RGB pixels (see :func:`serialized_image`)."""
    h, w = image_bgr.shape[:2]
    msg = RawImage(frame_id=CAMERA_FRAME, width=w, height=h, encoding="rgb8", step=3 * w)
    msg.timestamp.FromNanoseconds(stamp_ns)
    return msg, np.asarray(cv2.cvtColor(image_bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)


def depth_image(depth: UInt16Array, stamp_ns: int) -> tuple[RawImage, UInt16Array]:
    """A ``(H, W) uint16`` depth image as a ``16UC1`` RawImage without its data, and
    the little-endian pixels (see :func:`serialized_image`)."""
    h, w = depth.shape
    msg = RawImage(frame_id=CAMERA_FRAME, width=w, height=h, encoding="16UC1", step=2 * w)
    msg.timestamp.FromNanoseconds(stamp_ns)
    return msg, np.ascontiguousarray(depth, dtype="<u2")


def serialized_image(msg: RawImage, pixels: UInt8Array | UInt16Array) -> list[bytes | memoryview]:
    """The serialized RawImage ``msg`` with ``pixels`` as its data, in pieces that
    share the pixels' memory (the bytes are those of ``SerializeToString`` with the
    data set, which would copy the pixels three times)."""
    data = np.ascontiguousarray(pixels).data.cast("B")
    rest = memoryview(msg.SerializeToString())
    after = next((s for n, s in _field_starts(rest) if n > _RAW_IMAGE_DATA), len(rest))
    tag = _varint_bytes(_RAW_IMAGE_DATA << 3 | 2) + _varint_bytes(len(data))
    return [rest[:after], tag, data, rest[after:]]


def _varint_bytes(value: int) -> bytes:
    out = bytearray()
    while value >= 0x80:
        out.append(value & 0x7F | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def _varint(buf: memoryview, pos: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if pos >= len(buf):
            raise ValueError("protobuf message ends inside a varint")
        byte = buf[pos]
        value |= (byte & 0x7F) << shift
        pos += 1
        if byte < 0x80:
            return value, pos
        shift += 7


_RAW_IMAGE_DATA = RawImage.DESCRIPTOR.fields_by_name["data"].number


def _fields(buf: memoryview) -> Iterator[tuple[int, int, int, int]]:
    """Field number, start of the field, start and end of its value, of every field
    of a serialized protobuf message."""
    pos = 0
    while pos < len(buf):
        start = pos
        key, pos = _varint(buf, pos)
        wire = key & 7
        value = pos
        if wire == 0:
            pos = _varint(buf, pos)[1]
        elif wire == 2:
            n, value = _varint(buf, pos)
            pos = value + n
        elif wire in (1, 5):
            pos += 8 if wire == 1 else 4
        else:
            raise ValueError(f"protobuf wire type {wire} is not supported here")
        if pos > len(buf):
            raise ValueError("protobuf message ends inside a field")
        yield key >> 3, start, value, pos


def _field_starts(buf: memoryview) -> Iterator[tuple[int, int]]:
    for number, start, _, _ in _fields(buf):
        yield number, start


def split_raw_image(buf: memoryview) -> tuple[RawImage, memoryview]:
    """A serialized RawImage as the message without its pixels and a view of the pixel
    bytes in ``buf`` (protobuf would copy the megabyte twice: when parsing and on each
    access of ``data``)."""
    rest: list[memoryview] = []
    pixels = buf[:0]
    for number, start, value, end in _fields(buf):
        if number == _RAW_IMAGE_DATA:
            pixels = buf[value:end]
        else:
            rest.append(buf[start:end])
    msg = RawImage()
    msg.ParseFromString(b"".join(rest))
    return msg, pixels


def image_from_message(
    msg: RawImage, data: bytes | memoryview | None = None
) -> UInt8Array | UInt16Array:
    """The numpy image of an ``rgb8`` (returned BGR) or ``16UC1`` RawImage; ``data``:
    its pixel bytes when they are kept apart (:func:`split_raw_image`)."""
    layouts: dict[str, tuple[np.dtype[Any], int]] = {
        "rgb8": (np.dtype(np.uint8), 3),
        "16UC1": (np.dtype("<u2"), 1),
    }
    if msg.encoding not in layouts:
        raise ValueError(f"image encoding {msg.encoding!r} is not rgb8 or 16UC1")
    dtype, channels = layouts[msg.encoding]
    row = msg.width * channels * dtype.itemsize
    if data is None:
        data = msg.data  # a copy on every access
    if msg.step != row or len(data) != row * msg.height:
        raise ValueError(
            f"{msg.encoding} image of {msg.width}x{msg.height} has step {msg.step} and "
            f"{len(data)} bytes; expected step {row} and {row * msg.height} bytes"
        )
    flat = np.frombuffer(data, dtype=dtype)
    if channels == 3:
        bgr = cv2.cvtColor(flat.reshape(msg.height, msg.width, 3), cv2.COLOR_RGB2BGR)
        return np.asarray(bgr, dtype=np.uint8)
    return flat.reshape(msg.height, msg.width).astype(np.uint16)


def calibration_message(intr: CameraIntrinsics, stamp_ns: int) -> CameraCalibration:
    """Pinhole intrinsics without distortion as a CameraCalibration."""
    k = intr.as_matrix()
    p = np.zeros((3, 4))
    p[:, :3] = k
    msg = CameraCalibration(
        frame_id=CAMERA_FRAME,
        width=intr.width,
        height=intr.height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=k.ravel().tolist(),
        R=np.eye(3).ravel().tolist(),
        P=p.ravel().tolist(),
    )
    msg.timestamp.FromNanoseconds(stamp_ns)
    return msg


def intrinsics_from_message(msg: CameraCalibration, depth_scale: float) -> CameraIntrinsics:
    """The CameraIntrinsics of a CameraCalibration (``depth_scale`` is not part of it)."""
    if len(msg.K) != 9:
        raise ValueError(f"camera calibration has {len(msg.K)} K entries, expected 9")
    k = list(msg.K)
    return CameraIntrinsics(
        width=msg.width,
        height=msg.height,
        fx=k[0],
        fy=k[4],
        cx=k[2],
        cy=k[5],
        depth_scale=depth_scale,
    )


def transform_message(camera_to_base: FloatArray, stamp_ns: int) -> FrameTransform:
    """The camera optical frame's pose in the base frame as a FrameTransform (for
    viewers: the rotation is orthonormalised into a quaternion)."""
    msg = FrameTransform(parent_frame_id=BASE_FRAME, child_frame_id=CAMERA_FRAME)
    msg.timestamp.FromNanoseconds(stamp_ns)
    t = camera_to_base[:3, 3]
    msg.translation.x, msg.translation.y, msg.translation.z = (float(v) for v in t)
    x, y, z, w = (float(v) for v in quaternion(camera_to_base[:3, :3]))
    msg.rotation.x, msg.rotation.y, msg.rotation.z, msg.rotation.w = x, y, z, w
    return msg


def quaternion(rotation: FloatArray) -> FloatArray:
    """The unit quaternion (x, y, z, w) of a 3 x 3 rotation matrix, orthonormalised
    first when it is not orthonormal to 1e-12 (by SVD), then by the largest of the
    diagonal and the trace (Markley's method): scipy's ``Rotation.from_matrix(m).as_quat()``
    bit for bit (a test compares them), without importing ``scipy.spatial`` (0.4-0.9 s)."""
    m = np.asarray(rotation, dtype=np.float64)
    if not np.linalg.det(m) > 0:
        raise ValueError(f"not a rotation (determinant <= 0: a left-handed frame?): {m.tolist()}")
    if not np.all(np.isclose(m @ m.T, np.eye(3), atol=1e-12)):
        u, _, vt = np.linalg.svd(m)
        m = u @ vt
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2], trace]))
    q = np.empty(4)
    if i == 3:
        q[:] = (m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1], 1 + trace)
    else:
        j, k = (i + 1) % 3, (i + 2) % 3
        q[i] = 1 - trace + 2 * m[i, i]
        q[j] = m[j, i] + m[i, j]
        q[k] = m[k, i] + m[i, k]
        q[3] = m[k, j] - m[j, k]
    return q / np.sqrt(q @ q)


def cloud_message(points: FloatArray, stamp_ns: int, frame_id: str, dtype: type) -> PointCloud:
    """An ``(N, 3)`` cloud as a PointCloud with x, y, z fields of ``dtype``
    (float32 or float64)."""
    data = np.ascontiguousarray(points, dtype=np.dtype(dtype).newbyteorder("<"))
    kind = _FLOAT_TYPES[np.dtype(dtype)]
    size = data.dtype.itemsize
    msg = PointCloud(
        frame_id=frame_id,
        point_stride=3 * size,
        fields=[
            PackedElementField(name=n, offset=i * size, type=kind) for i, n in enumerate("xyz")
        ],
        data=data.tobytes(),
    )
    msg.timestamp.FromNanoseconds(stamp_ns)
    msg.pose.orientation.w = 1.0
    return msg


def points_from_message(msg: PointCloud) -> FloatArray:
    """The ``(N, 3) float64`` points of a PointCloud written by :func:`cloud_message`."""
    kinds = {f.type for f in msg.fields}
    names = [f.name for f in msg.fields]
    if names != ["x", "y", "z"] or len(kinds) != 1:
        raise ValueError(f"point cloud fields {names} are not x, y, z of one type")
    dtype = next((d for d, k in _FLOAT_TYPES.items() if k in kinds), None)
    if dtype is None or msg.point_stride != 3 * dtype.itemsize:
        raise ValueError(f"point cloud of stride {msg.point_stride} is not packed x, y, z floats")
    if len(msg.data) % msg.point_stride:
        raise ValueError(f"point cloud data of {len(msg.data)} bytes is not whole points")
    flat = np.frombuffer(msg.data, dtype=dtype.newbyteorder("<"))
    return flat.reshape(-1, 3).astype(np.float64)
