"""Protocol version 3 in the codec: round trips, golden frames, lengths, corruption, validation."""

from __future__ import annotations

import binascii

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from softwrist.errors import ConfigError
from softwrist.hardware.codec import (
    DEVICE_TO_HOST,
    HOST_TO_DEVICE,
    MAX_FRAME_BYTES,
    CameraFrame,
    Decoder,
    GetStatus,
    Hello,
    Message,
    OnboardStatus,
    PathSegment,
    SetMode,
    encode,
)

seqs = st.integers(0, 65535)
u32 = st.integers(0, 2**32 - 1)
urad = st.integers(-4_000_000, 4_000_000)
pairs = st.tuples(urad, urad)


@st.composite
def covariances(draw: st.DrawFn) -> tuple[int, int, int] | None:
    if draw(st.booleans()):
        return None
    cxx, cyy = draw(st.integers(0, 2**32 - 1)), draw(st.integers(0, 2**32 - 1))
    bound = min(int(np.sqrt(float(cxx) * cyy)), 2**31 - 1)
    return (cxx, draw(st.integers(-bound, bound)), cyy)


v3_messages: st.SearchStrategy[Message] = st.one_of(
    st.builds(Hello, seqs, st.none() | st.integers(0, 255)),
    st.builds(CameraFrame, seqs, u32, pairs, covariances()),
    st.builds(PathSegment, seqs, u32, st.integers(0, 2**31 - 1), pairs, pairs),
    st.builds(SetMode, seqs, st.integers(0, 1), u32),
    st.builds(GetStatus, seqs),
    st.builds(
        OnboardStatus,
        seqs,
        u32,
        st.tuples(*[st.integers(-999_999, 999_999)] * 4),
        st.tuples(*[st.integers(0, 65535)] * 4),
        st.integers(0, 255),
        st.integers(0, 65535),
        st.integers(0, 255),
    ),
)


def _crc_frame(payload: bytes) -> bytes:
    """A frame built with the standard library's CRC-16/CCITT-FALSE (independent of codec)."""
    return b"$" + payload + b"*" + f"{binascii.crc_hqx(payload, 0xFFFF):04X}".encode() + b"\n"


@given(v3_messages)
def test_every_version3_message_round_trips_within_the_frame_limit(msg: Message) -> None:
    frame = encode(msg)
    assert len(frame) <= MAX_FRAME_BYTES
    assert Decoder().feed(frame) == [msg]


@pytest.mark.parametrize(
    ("payload", "message"),
    [
        (b"H,1,3", Hello(1, 3)),
        (b"C,5,1500000,610865,-2", CameraFrame(5, 1_500_000, (610_865, -2))),
        (b"C,6,0,1,2,100,-50,400", CameraFrame(6, 0, (1, 2), (100, -50, 400))),
        (b"R,7,500000,1300000,0,0,610865,0",
         PathSegment(7, 500_000, 1_300_000, (0, 0), (610_865, 0))),
        (b"M,8,1,4294967295", SetMode(8, 1, 2**32 - 1)),
        (b"G,9", GetStatus(9)),
        (b"O,9,1000,-373,-373,437,437,1000,1000,1002,1002,33,0,1",
         OnboardStatus(9, 1000, (-373, -373, 437, 437), (1000, 1000, 1002, 1002), 33, 0, 1)),
    ],
)  # fmt: skip
def test_golden_frames_match_an_independent_crc(payload: bytes, message: Message) -> None:
    assert encode(message) == _crc_frame(payload)
    assert Decoder().feed(_crc_frame(payload)) == [message]


def test_the_longest_frames_fit() -> None:
    status = OnboardStatus(65535, 2**32 - 1, (-999_999,) * 4, (65535,) * 4, 255, 65535, 255)
    frame = CameraFrame(65535, 2**32 - 1, (-4_000_000,) * 2, (2**32 - 1, -(2**31), 2**32 - 1))
    assert len(encode(status)) == 95 and len(encode(frame)) == 77  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "payload",
    [
        b"C,1,0,1",  # too few fields
        b"C,1,0,1,2,3,4",  # a partial covariance
        b"C,1,0,4000001,0",  # beyond +-4 rad
        b"C,1,0,0,0,1,5,1",  # not positive semi-definite
        b"C,1,4294967296,0,0",  # time beyond 32 bits
        b"R,1,0,-1,0,0,0,0",  # negative duration
        b"M,1,2,0",  # unknown mode
        b"G,1,0",  # extra field
        b"H,1,256",  # version beyond a byte
        b"O,1,0,1000000,0,0,0,0,0,0,0,0,0,0",  # target beyond 7 characters
    ],
)
def test_invalid_version3_frames_are_rejected(payload: bytes) -> None:
    decoder = Decoder()
    assert decoder.feed(_crc_frame(payload) + encode(GetStatus(3))) == [GetStatus(3)]
    assert decoder.rejected_frames == 1


@pytest.mark.parametrize(
    "build",
    [
        lambda: CameraFrame(1, -1, (0, 0)),
        lambda: CameraFrame(1, 0, (0, 0), (1, 2, 1)),
        lambda: CameraFrame(1, 0, (0,)),  # type: ignore[arg-type]
        lambda: PathSegment(1, 0, 0, (0, 0), (5_000_000, 0)),
        lambda: SetMode(1, 3, 0),
        lambda: OnboardStatus(1, 0, (0, 0, 0, 0), (70000, 0, 0, 0)),
        lambda: Hello(1, -1),
    ],
)
def test_invalid_fields_raise_config_error(build: object) -> None:
    with pytest.raises(ConfigError, match="must"):
        build()  # type: ignore[operator]


def test_directions_of_the_new_types() -> None:
    assert {CameraFrame, PathSegment, SetMode, GetStatus} <= set(HOST_TO_DEVICE)
    assert OnboardStatus in DEVICE_TO_HOST and OnboardStatus not in HOST_TO_DEVICE
    device = Decoder(HOST_TO_DEVICE)
    echo = OnboardStatus(1, 0, (0, 0, 0, 0), (0, 0, 0, 0))
    assert device.feed(encode(echo) + encode(GetStatus(2))) == [GetStatus(2)]
    assert device.rejected_frames == 1


def test_corrupted_frames_never_decode_as_another_message() -> None:
    """Every single-byte deletion and single-bit flip of 300 random version 3 frames."""
    rng = np.random.default_rng(33)
    trials = wrong = 0
    for _ in range(300):
        u = tuple(int(x) for x in rng.integers(-800_000, 800_001, 2))
        msg = CameraFrame(int(rng.integers(0, 65536)), int(rng.integers(0, 2**32)), u)  # type: ignore[arg-type]
        frame = encode(msg)
        variants = [frame[:i] + frame[i + 1 :] for i in range(1, len(frame) - 1)]
        for i in range(1, len(frame) - 1):
            for bit in range(7):  # the 8th bit makes a non-ASCII byte, rejected anyway
                flipped = bytearray(frame)
                flipped[i] ^= 1 << bit
                variants.append(bytes(flipped))
        for v in variants:
            trials += 1
            out = Decoder().feed(v)
            wrong += bool(out) and out != [msg]
    assert trials > 80_000  # 89,568
    assert wrong == 0  # measured: 0 (the chance per variant is about 2^-16)
