"""Image files (addon/blender/files.py, written through atomic.py): formats, depths, orientation, colour, atomicity.

The module is taken from the installed extension, and OpenImageIO from the bpy wheel
through the add-on's own ``open_image_io()``; files are checked both through
``read_pixels`` and raw with OpenImageIO, so one cannot hide the other's mistake.

The sRGB expectations never come from the add-on's own ``srgb_encode``/``srgb_decode``
(a wrong curve there would move the files and the expectation together): they come from
the formula written out below, from exact values, and from OpenImageIO's own
linear → sRGB conversion.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

CASES = [  # (format, depth, extension)
    ("OPEN_EXR", "HALF", ".exr"),
    ("OPEN_EXR", "FLOAT", ".exr"),
    ("PNG", "8", ".png"),
    ("PNG", "16", ".png"),
    ("TIFF", "8", ".tif"),
    ("TIFF", "16", ".tiff"),
    ("TIFF", "FLOAT", ".tif"),
]
CASE_IDS = [f"{fmt}-{depth}{ext}" for fmt, depth, ext in CASES]
STEPS = {"8": 255, "16": 65535}
HALF_EPS = 2.0**-11  # half's relative rounding error (10-bit mantissa, round to nearest)
HALF_TINY = 2.0**-25  # half's absolute rounding error among subnormals (below 2**-14)


def srgb_encoded(linear):
    """IEC 61966-2-1, written out from the spec: 12.92·x up to 0.0031308, else
    1.055·x^(1/2.4) − 0.055; x clamped to [0, 1]."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1.0 / 2.4) - 0.055)


def srgb_decoded(encoded):
    """Its inverse: v/12.92 up to 0.04045, else ((v + 0.055)/1.055)^2.4."""
    v = np.clip(np.asarray(encoded, np.float64), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


# Linear → sRGB-encoded, worked out by hand from the formula: the toe (12.92·x), its end,
# 18 % grey, half, and the ends.
SRGB_SPOT_VALUES = [
    (0.0, 0.0), (0.001, 0.01292), (0.0031308, 0.040449936), (0.18, 0.461356129500),
    (0.5, 0.735356983052), (1.0, 1.0),
]


def gradient(height: int = 16, width: int = 300) -> np.ndarray:
    """RGBA ramps across and up, with values below 0 and above 1 and alpha below 1
    (colours must not be divided or multiplied by alpha on the way)."""
    x = np.linspace(-0.25, 1.5, width, dtype=np.float32)
    y = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None]
    pixels = np.empty((height, width, 4), np.float32)
    pixels[..., 0] = x
    pixels[..., 1] = 1.0 - x[::-1] * 0.5
    pixels[..., 2] = y * np.linspace(0.0, 1.0, width)  # tiny values near 0: sRGB's linear toe
    pixels[..., 3] = np.clip(0.1 + y * x, 0.0, 1.0)
    return pixels


def read_raw(oiio, path):
    """(spec, data) of the file as stored: top row first, native type, alpha not touched."""
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    image = oiio.ImageInput.open(str(path), config)
    assert image is not None, oiio.geterror()
    spec = image.spec()
    data = image.read_image(spec.format)
    image.close()
    return spec, data


def folder_names(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# --- the small functions -----------------------------------------------------------------


def test_formats_and_depths(files):
    assert files.FORMATS == ("OPEN_EXR", "PNG", "TIFF")
    assert files.depth_choices("OPEN_EXR") == ("HALF", "FLOAT")
    assert files.depth_choices("PNG") == ("8", "16")
    assert files.depth_choices("TIFF") == ("8", "16", "FLOAT")
    with pytest.raises(ValueError, match="unknown image format 'JPEG'"):
        files.depth_choices("JPEG")


@pytest.mark.parametrize(("name", "expected"), [
    ("a.exr", "OPEN_EXR"), ("/x/B.EXR", "OPEN_EXR"), ("c.png", "PNG"), ("d.tif", "TIFF"),
    ("e.TIFF", "TIFF"), ("with.dots.png", "PNG"),
])
def test_format_from_path(files, name, expected):
    assert files.format_from_path(name) == expected


@pytest.mark.parametrize("name", ["a.jpg", "noextension", "a.png.bak", ".png"])
def test_unknown_extension_is_a_clear_error(files, tmp_path, name):
    with pytest.raises(ValueError, match="unknown image extension"):
        files.format_from_path(name)
    with pytest.raises(ValueError, match=f"{name}: unknown image extension"):
        files.save_pixels(gradient(), tmp_path / name)
    assert folder_names(tmp_path) == []


def test_bad_arguments_are_value_errors_and_write_nothing(files, tmp_path):
    pixels = gradient()
    with pytest.raises(ValueError, match=r"'\.png' is for PNG files, not OPEN_EXR"):
        files.save_pixels(pixels, tmp_path / "a.png", "OPEN_EXR")
    with pytest.raises(ValueError, match="PNG cannot be written with depth 'FLOAT'; choose one of 8, 16"):
        files.save_pixels(pixels, tmp_path / "a.png", depth="FLOAT")
    with pytest.raises(ValueError, match="unknown image format"):
        files.save_pixels(pixels, tmp_path / "a.png", "BMP")
    with pytest.raises(ValueError, match=r"\(height, width, 4\).*\(16, 300, 3\)"):
        files.save_pixels(pixels[..., :3], tmp_path / "a.png")
    with pytest.raises(ValueError, match="non-empty"):
        files.save_pixels(np.zeros((0, 4, 4), np.float32), tmp_path / "a.png")
    assert folder_names(tmp_path) == []


def test_depth_may_be_an_int_and_defaults_to_the_first_choice(files, oiio, tmp_path):
    pixels = gradient(2, 3)
    for name, depth, stored in [("a.exr", None, "half"), ("b.png", None, "uint8"), ("c.tif", None, "uint8"),
                                ("d.png", 16, "uint16"), ("e.exr", "float", "float")]:
        assert files.save_pixels(pixels, str(tmp_path / name), depth=depth) == tmp_path / name
        assert str(read_raw(oiio, tmp_path / name)[0].format) == stored, name


# --- what the files hold -----------------------------------------------------------------


@pytest.mark.parametrize(("file_format", "depth", "ext"), CASES, ids=CASE_IDS)
def test_round_trip(files, tmp_path, file_format, depth, ext):
    pixels = gradient()
    path = files.save_pixels(pixels, tmp_path / f"gradient{ext}", file_format, depth)
    back = files.read_pixels(path)
    assert back.shape == pixels.shape and back.dtype == np.float32
    if depth == "FLOAT":
        np.testing.assert_array_equal(back, pixels)
    elif depth == "HALF":
        np.testing.assert_array_less(np.abs(back - pixels), HALF_EPS * np.abs(pixels) + HALF_TINY + 1e-12)
    else:
        # Quantised in encoded space: each encoded value is within half a step.
        step = 1.0 / STEPS[depth]
        clamped = np.clip(pixels, 0.0, 1.0)
        encoded_error = np.abs(srgb_encoded(back[..., :3]) - srgb_encoded(clamped[..., :3]))
        assert encoded_error.max() <= 0.5 * step + 1e-6
        assert np.abs(back[..., 3] - clamped[..., 3]).max() <= 0.5 * step + 1e-6
    assert folder_names(tmp_path) == [path.name], "no temporary file left"


@pytest.mark.parametrize(("file_format", "depth", "ext"), CASES, ids=CASE_IDS)
def test_bottom_row_first_in_blender_top_row_first_in_the_file(files, oiio, tmp_path, file_format, depth, ext):
    pixels = np.zeros((5, 7, 4), np.float32)
    pixels[...] = (0.0, 0.0, 1.0, 1.0)  # blue
    pixels[0] = (1.0, 0.0, 0.0, 1.0)  # Blender's row 0: the bottom row, red
    path = files.save_pixels(pixels, tmp_path / f"red-bottom{ext}", file_format, depth)
    spec, raw = read_raw(oiio, path)
    assert (spec.width, spec.height, spec.nchannels) == (7, 5, 4)
    top = 1.0 if depth in ("HALF", "FLOAT") else STEPS[depth]
    np.testing.assert_array_equal(raw[-1], np.tile([top, 0, 0, top], (7, 1)), "the file's last scanline is red")
    np.testing.assert_array_equal(raw[0], np.tile([0, 0, top, top], (7, 1)), "its first scanline is blue")
    np.testing.assert_array_equal(files.read_pixels(path)[0], pixels[0])


@pytest.mark.parametrize(("file_format", "depth", "ext"), [c for c in CASES if c[1] in STEPS],
                         ids=[i for c, i in zip(CASES, CASE_IDS, strict=True) if c[1] in STEPS])
def test_integer_files_store_srgb_encoded_colour_and_linear_alpha(files, oiio, tmp_path, file_format, depth, ext):
    pixels = gradient()
    path = files.save_pixels(pixels, tmp_path / f"encoded{ext}", file_format, depth)
    _, raw = read_raw(oiio, path)
    stored = raw[::-1].astype(np.float64)  # back to Blender's row order
    clamped = np.clip(pixels.astype(np.float64), 0.0, 1.0)
    expected = np.concatenate([srgb_encoded(clamped[..., :3]), clamped[..., 3:]], axis=-1) * STEPS[depth]
    # Rounded to nearest, not truncated: within half a step, and never a full step off.
    assert np.abs(stored - expected).max() <= 0.5 + 1e-6 * STEPS[depth]
    np.testing.assert_array_equal(stored, np.round(expected))


def test_the_stored_values_of_exact_srgb_spot_values(files, oiio, tmp_path):
    linear = np.array([v for v, _ in SRGB_SPOT_VALUES])
    encoded = np.array([e for _, e in SRGB_SPOT_VALUES])
    np.testing.assert_allclose(srgb_encoded(linear), encoded, rtol=1e-9, atol=1e-12)  # the formula above
    np.testing.assert_allclose(srgb_decoded(encoded), linear, rtol=1e-7, atol=1e-12)
    pixels = np.ones((1, len(linear), 4), np.float32)
    pixels[0, :, :3] = linear[:, None]
    _, raw = read_raw(oiio, files.save_pixels(pixels, tmp_path / "spots.png", depth="16"))
    np.testing.assert_array_equal(raw[0, :, :3], np.round(encoded * 65535)[:, None].repeat(3, axis=1))
    np.testing.assert_array_equal(raw[0, :, 3], 65535)


@pytest.mark.parametrize("depth", ["8", "16"])
def test_integer_files_agree_with_openimageio_s_own_srgb_conversion(files, oiio, tmp_path, depth):
    """OIIO's colorconvert lin_rec709 → sRGB (float32, within 1e-5 of the formula, measured)."""
    linear = np.linspace(0.0, 1.0, 4001, dtype=np.float32)
    source = oiio.ImageBuf(oiio.ImageSpec(len(linear), 1, 3, "float"))
    assert source.set_pixels(oiio.ROI(0, len(linear), 0, 1), np.repeat(linear[None, :, None], 3, axis=2))
    converted = oiio.ImageBufAlgo.colorconvert(source, "lin_rec709", "sRGB")
    assert not converted.has_error, converted.geterror()
    theirs = converted.get_pixels(oiio.FLOAT)[0, :, 0].astype(np.float64) * STEPS[depth]
    pixels = np.ones((1, len(linear), 4), np.float32)
    pixels[0, :, :3] = linear[:, None]
    _, raw = read_raw(oiio, files.save_pixels(pixels, tmp_path / f"ramp-{depth}.png", depth=depth))
    stored = raw[0, :, 0].astype(np.float64)
    assert np.abs(stored - theirs).max() <= 0.5 + 1e-5 * STEPS[depth]


def test_png_clamps_out_of_range_and_nan(files, oiio, tmp_path):
    pixels = np.array([[[-1.0, 2.0, np.nan, 1.5]]], np.float32)
    _, raw = read_raw(oiio, files.save_pixels(pixels, tmp_path / "clamped.png"))
    np.testing.assert_array_equal(raw[0, 0], [0, 255, 0, 255])


def test_float_files_keep_values_outside_zero_one(files, tmp_path):
    pixels = np.array([[[-0.5, 3.25, 1e-6, 0.5]]], np.float32)
    for name in ("wide.exr", "wide.tif"):
        back = files.read_pixels(files.save_pixels(pixels, tmp_path / name, depth="FLOAT"))
        np.testing.assert_array_equal(back, pixels)


@pytest.mark.parametrize(("file_format", "depth", "ext"), CASES, ids=CASE_IDS)
def test_colour_space_and_storage_metadata(files, oiio, tmp_path, file_format, depth, ext):
    path = files.save_pixels(gradient(2, 2), tmp_path / f"meta{ext}", file_format, depth)
    spec, _ = read_raw(oiio, path)
    assert str(spec.format) == {"HALF": "half", "FLOAT": "float", "8": "uint8", "16": "uint16"}[depth]
    assert tuple(spec.channelnames) == ("R", "G", "B", "A") and spec.alpha_channel == 3
    stored = spec.get_string_attribute("oiio:ColorSpace")
    # OIIO 3.0 reports the names it was given, 3.1 its canonical ones (lin_rec709_scene,
    # srgb_rec709_scene): compare through the colour config.
    config = oiio.ColorConfig()
    if file_format == "TIFF" and depth == "FLOAT":
        # OIIO's TIFF writer records only sRGB (as Exif ColorSpace 1): a float TIFF has no
        # colour-space tag, so it reads back unnamed, i.e. not sRGB.
        assert not stored or config.equivalent(stored, "lin_rec709")
    elif file_format == "OPEN_EXR":
        assert config.equivalent(stored, "lin_rec709"), stored
    else:
        assert config.equivalent(stored, "sRGB"), stored
    if file_format != "PNG":
        assert spec.get_string_attribute("compression") == "zip"


def test_read_pixels_of_a_grey_file_written_elsewhere(files, oiio, tmp_path):
    path = tmp_path / "grey.png"
    spec = oiio.ImageSpec(3, 2, 1, "uint8")
    output = oiio.ImageOutput.create(str(path))
    assert output.open(str(path), spec)
    assert output.write_image(np.array([[[0], [128], [255]], [[10], [20], [30]]], np.uint8))
    assert output.close()
    back = files.read_pixels(path)
    assert back.shape == (2, 3, 4)
    # 128/255 decodes to ((128/255 + 0.055)/1.055)^2.4 = 0.2158605001 (worked out by hand).
    np.testing.assert_allclose(back[1, :, 0], [0.0, 0.2158605001, 1.0], rtol=1e-6)
    np.testing.assert_allclose(back[0, :, 0], srgb_decoded(np.array([10, 20, 30]) / 255), rtol=1e-6)
    np.testing.assert_array_equal(back[..., 0], back[..., 2])
    np.testing.assert_array_equal(back[..., 3], 1.0)


def test_read_pixels_of_a_missing_file_is_an_os_error(files, tmp_path):
    with pytest.raises(OSError, match="cannot read .*missing.png"):
        files.read_pixels(tmp_path / "missing.png")


def test_path_with_spaces_and_non_ascii_characters(files, tmp_path):
    folder = tmp_path / "dossier été ✓"
    folder.mkdir()
    pixels = gradient(4, 4)
    for name in ("ünï cödé 图像.exr", "ünï cödé 图像.png", "Łódź ñ.tif"):
        path = files.save_pixels(pixels, folder / name, depth="FLOAT" if name.endswith(".exr") else None)
        assert path == folder / name and path.is_file()
    np.testing.assert_array_equal(files.read_pixels(folder / "ünï cödé 图像.exr"), pixels)
    assert folder_names(folder) == sorted(["ünï cödé 图像.exr", "ünï cödé 图像.png", "Łódź ñ.tif"])


def test_a_name_near_the_255_byte_limit(files, tmp_path):
    name = "图" * 83 + ".png"  # 253 bytes: the temporary name must shorten it, not fail
    assert len(os.fsencode(name)) == 253
    assert files.save_pixels(gradient(2, 2), tmp_path / name).is_file()
    assert folder_names(tmp_path) == [name]


# --- where it cannot write: clear errors, nothing left behind ----------------------------


def test_folder_that_does_not_exist(files, tmp_path):
    with pytest.raises(FileNotFoundError, match=r"the folder .*nowhere does not exist"):
        files.save_pixels(gradient(), tmp_path / "nowhere" / "a.png")
    assert folder_names(tmp_path) == []


def test_path_that_is_a_folder(files, tmp_path):
    (tmp_path / "taken.png").mkdir()
    with pytest.raises(IsADirectoryError, match="taken.png: it is a folder"):
        files.save_pixels(gradient(), tmp_path / "taken.png")
    assert folder_names(tmp_path) == ["taken.png"] and not any((tmp_path / "taken.png").iterdir())


def test_parent_that_is_a_file(files, tmp_path):
    (tmp_path / "plain").write_bytes(b"x")
    with pytest.raises(NotADirectoryError, match="plain is not a folder"):
        files.save_pixels(gradient(), tmp_path / "plain" / "a.png")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder(files, tmp_path):
    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        with pytest.raises(PermissionError, match="the folder .*locked is not writable"):
            files.save_pixels(gradient(), folder / "a.png")
        assert folder_names(folder) == []
    finally:
        folder.chmod(0o755)


@pytest.fixture
def existing(tmp_path):
    """A file already at the target: its bytes must survive every failure."""
    path = tmp_path / "target.png"
    path.write_bytes(b"the old file")
    return path


def test_overwrite_false_refuses_an_existing_file(files, existing):
    with pytest.raises(FileExistsError, match="target.png: the file exists"):
        files.save_pixels(gradient(), existing, overwrite=False)
    assert existing.read_bytes() == b"the old file"
    assert folder_names(existing.parent) == ["target.png"]
    fresh = files.save_pixels(gradient(), existing.with_name("fresh.png"), overwrite=False)
    assert fresh.is_file()


def test_overwrite_replaces_an_existing_file(files, existing):
    files.save_pixels(gradient(), existing)
    assert files.read_pixels(existing).shape == gradient().shape
    assert folder_names(existing.parent) == ["target.png"]


def test_overwrite_false_never_clobbers_a_file_that_appears_while_writing(files, oiio, monkeypatch, tmp_path):
    target = tmp_path / "race.png"
    close = oiio.ImageOutput.close

    def close_while_another_program_writes(self):
        target.write_bytes(b"written meanwhile")
        return close(self)

    monkeypatch.setattr(oiio.ImageOutput, "close", close_while_another_program_writes)
    with pytest.raises(FileExistsError, match="race.png: the file exists"):
        files.save_pixels(gradient(), target, overwrite=False)
    assert target.read_bytes() == b"written meanwhile"
    assert folder_names(tmp_path) == ["race.png"]


def half_then_fail():
    """A write_image that writes half the scanlines, then reports failure."""

    def write_image(self, data, *args):
        half = data.shape[0] // 2
        assert self.write_scanlines(0, half, 0, data[:half])
        return False

    return write_image


def test_a_write_failing_midway_leaves_nothing(files, oiio, monkeypatch, tmp_path, existing):
    monkeypatch.setattr(oiio.ImageOutput, "write_image", half_then_fail())
    for name in ("new.exr", "new.tif", "new.png"):
        with pytest.raises(OSError, match=f"cannot write .*{name}"):
            files.save_pixels(gradient(), tmp_path / name)
    with pytest.raises(OSError, match="cannot write .*target.png"):
        files.save_pixels(gradient(), existing)
    assert existing.read_bytes() == b"the old file"
    assert folder_names(tmp_path) == ["target.png"], "no new file, no temporary file"


def test_an_exception_inside_openimageio_becomes_an_os_error(files, oiio, monkeypatch, existing):
    def explode(self, data, *args):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(oiio.ImageOutput, "write_image", explode)
    with pytest.raises(OSError, match="cannot write .*target.png: disk on fire"):
        files.save_pixels(gradient(), existing)
    assert existing.read_bytes() == b"the old file"
    assert folder_names(existing.parent) == ["target.png"]


def test_an_interrupt_while_writing_leaves_nothing(files, oiio, monkeypatch, existing):
    def interrupt(self, data, *args):
        raise KeyboardInterrupt

    monkeypatch.setattr(oiio.ImageOutput, "write_image", interrupt)
    with pytest.raises(KeyboardInterrupt):
        files.save_pixels(gradient(), existing.with_name("other.exr"))
    assert folder_names(existing.parent) == ["target.png"]


def test_a_failing_rename_leaves_the_old_file(files, monkeypatch, existing):
    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(OSError, match="cannot write .*target.png: Permission denied"):
        files.save_pixels(gradient(), existing)
    assert existing.read_bytes() == b"the old file"
    assert folder_names(existing.parent) == ["target.png"]


def test_the_temporary_file_is_hidden_next_to_the_target_with_its_extension(files, oiio, monkeypatch, tmp_path):
    seen = []
    open_ = oiio.ImageOutput.open

    def spy(self, name, *args):
        seen.append(name)
        return open_(self, name, *args)

    monkeypatch.setattr(oiio.ImageOutput, "open", spy)
    files.save_pixels(gradient(), tmp_path / "shot.tiff")
    (temp,) = seen
    assert os.path.dirname(temp) == str(tmp_path)
    name = os.path.basename(temp)
    assert name.startswith(".shot.tmp-") and name.endswith(".tiff")
    assert not os.path.exists(temp)
