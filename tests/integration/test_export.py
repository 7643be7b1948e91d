"""``shading_models.export_image``: EXR, PNG, TIFF and CMYK TIFF files of an image datablock.

Files are read back raw with OpenImageIO (CMYK with ``oiio:RawColor`` = 1, so OIIO does not
turn the inks back into RGB) and through ``files.read_pixels``.

CMYK tolerance. OpenImageIO converts the 8-bit sRGB-encoded RGB it is given (the add-on
quantises it, to nearest) to 8-bit inks. Measured on all 2²⁴ 8-bit RGB triples (OIIO
3.0.9, 3.0.19, 3.1.16): OIIO's inks equal ``rgb_to_cmyk(rgb8 / 255)`` to within half a
step (rounded to nearest; ties either way), K exactly. Against the spec's formula of the
unquantised colour, ``rgb_to_cmyk(srgb_encode(linear))``, the 8-bit quantisation of RGB
adds: K within 0.5 step; C, M, Y within ``0.5 + 1/m`` steps, where m ∈ (0, 1] is the
quantised max(R, G, B) (derived: ``C = 1 − R/m``; measured on 10⁶ random colours, the
worst case reaches 0.998 of that bound). That is at most 1.5 steps for saturated and
white colours, 2.5 steps for m ≥ ½ (measured worst 2.23), and grows without bound toward
black, where the inks are scaled by 1 − K ≈ 0 and hardly show: the colour they print,
``cmyk_to_rgb``, stays within 1 step of the screen's (measured worst 0.993), and OIIO's own
CMYK → RGB on reading gives back exactly the 8-bit RGB it was given (all 2²⁴ triples).

The expectations never come from the add-on's own colour code (``srgb_encode``,
``rgb_to_cmyk``: a wrong curve or formula there would move files and expectation
together): :func:`srgb_encoded`, :func:`srgb_decoded` and :func:`naive_cmyk` below are the
spec's formulas written out, and the patches' inks are written by hand.
"""

from __future__ import annotations

import importlib
import math

import bpy
import numpy as np
import pytest

STEP = 1.0 / 255.0
HALF_EPS = 2.0**-11  # half float's relative rounding error
HALF_TINY = 2.0**-25


def srgb_encoded(linear):
    """IEC 61966-2-1 from the spec: 12.92·x up to 0.0031308, else 1.055·x^(1/2.4) − 0.055."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1.0 / 2.4) - 0.055)


def srgb_decoded(encoded):
    """Its inverse: v/12.92 up to 0.04045, else ((v + 0.055)/1.055)^2.4."""
    v = np.clip(np.asarray(encoded, np.float64), 0.0, 1.0)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def naive_cmyk(rgb):
    """The spec's CMYK: K = 1 − max(R, G, B); C = (1 − R − K)/(1 − K), likewise M, Y; 0 if K = 1."""
    rgb = np.asarray(rgb, np.float64)
    k = 1.0 - rgb.max(axis=-1, keepdims=True)
    paper = 1.0 - k
    cmy = np.divide(1.0 - rgb - k, paper, out=np.zeros_like(rgb), where=paper > 0)
    return np.concatenate([cmy, k], axis=-1)


def printed(cmyk):
    """The colour inks print: R = (1 − C)(1 − K), likewise G, B."""
    return (1.0 - cmyk[..., :3]) * (1.0 - cmyk[..., 3:])


def export(**options):
    return bpy.ops.shading_models.export_image(**options)


def read_raw(oiio, path, raw_color=False):
    """(spec, data) as stored: top row first, native type, colours untouched."""
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    if raw_color:
        config.attribute("oiio:RawColor", 1)
    image = oiio.ImageInput.open(str(path), config)
    assert image is not None, oiio.geterror()
    spec = image.spec()
    data = image.read_image(spec.format)
    image.close()
    return spec, np.asarray(data).reshape(spec.height, spec.width, spec.nchannels)


def premultiplied(pixels):
    """RGBA with the colour multiplied by alpha: what Blender's float buffers hold."""
    out = np.array(pixels, np.float32)
    out[..., :3] *= out[..., 3:]
    return out


def straight(pixels):
    """The colour :func:`premultiplied` came from (0 where alpha is 0), written out."""
    out = np.array(pixels, np.float32)
    alpha = out[..., 3:]
    out[..., :3] = np.where(alpha > 0, out[..., :3] / np.where(alpha > 0, alpha, 1), 0)
    return out


def new_image(name, pixels, float_buffer):
    """An image datablock of (H, W, 4) straight ``pixels`` (bottom row first; linear if
    float, sRGB-encoded if 8-bit), stored as Image.pixels holds them: a float image's
    premultiplied by alpha, as Blender's float buffers are (a 16-bit RGBA PNG loads so:
    measured), an 8-bit image's as they are."""
    height, width, _ = pixels.shape
    image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=float_buffer)
    image.alpha_mode = "STRAIGHT"
    stored = premultiplied(pixels) if float_buffer else pixels
    image.pixels.foreach_set(np.ascontiguousarray(stored, np.float32).ravel())
    image.update()
    return image


def image_pixels(image):
    width, height = image.size
    buffer = np.empty(width * height * 4, np.float32)
    image.pixels.foreach_get(buffer)
    return buffer.reshape(height, width, 4)


def colours(height=24, width=40, seed=3):
    """Linear RGBA: random colours biased toward dark (where sRGB and CMYK are touchiest),
    the primaries, and alpha below 1."""
    rng = np.random.default_rng(seed)
    pixels = np.empty((height, width, 4), np.float32)
    pixels[..., :3] = rng.random((height, width, 3)) ** 2.5
    pixels[..., 3] = rng.random((height, width))
    primaries = np.eye(3).repeat(2, axis=0)[:width]
    pixels[0, : len(primaries), :3] = primaries
    return pixels


def folder_names(folder):
    return sorted(p.name for p in folder.iterdir())


# --- CMYK --------------------------------------------------------------------------------


def test_cmyk_inks_follow_the_spec_formula_of_the_srgb_colour(files, oiio, tmp_path):
    linear = colours()
    linear[..., 3] = 1.0  # opaque: the inks of the colour itself (over paper: test_cmyk_paper.py)
    image = new_image("Colours", linear, float_buffer=True)
    path = tmp_path / "inks.tif"
    assert export(image=image.name, filepath=str(path), format="TIFF_CMYK") == {"FINISHED"}
    spec, raw = read_raw(oiio, path, raw_color=True)
    assert (spec.width, spec.height, spec.nchannels) == (40, 24, 4)
    assert str(spec.format) == "uint8"
    assert tuple(spec.channelnames) == ("C", "M", "Y", "K")
    assert spec.get_string_attribute("tiff:ColorSpace") == "CMYK"
    inks = raw[::-1].astype(np.float64)  # Blender's row order

    encoded = srgb_encoded(linear[..., :3])
    expected = naive_cmyk(encoded) * 255.0
    error = np.abs(inks - expected)
    quantised_max = np.round(encoded * 255.0).max(axis=-1) / 255.0
    assert error[..., 3].max() <= 0.5 + 1e-6, "K within half a step"
    bright = quantised_max > 0
    bound = 0.5 + 1.0 / quantised_max[bright]
    assert np.all(error[bright][:, :3] <= bound[:, None] + 1e-6), "C, M, Y within 0.5 + 1/m steps"
    assert error[quantised_max >= 0.5][:, :3].max() <= 2.5, "within 2.5 steps where max(R, G, B) >= 1/2"
    np.testing.assert_array_equal(inks[~bright], np.tile([0, 0, 0, 255], ((~bright).sum(), 1)))

    # Exactly OIIO's conversion of the 8-bit colour: the formula of those bytes, rounded.
    exact = naive_cmyk(np.round(encoded * 255.0) / 255.0) * 255.0
    assert np.abs(inks - exact).max() <= 0.5 + 1e-6
    # The colour the inks print stays close to the screen's, dark colours included.
    assert np.abs(printed(inks / 255.0) - encoded).max() <= 1.0 * STEP + 1e-9
    np.testing.assert_array_equal(image_pixels(image), linear, "the image is not changed")
    assert (image.source, image.filepath) == ("GENERATED", "")
    # files.read_cmyk agrees with the raw read.
    np.testing.assert_array_equal(files.read_cmyk(path) * 255.0, inks.astype(np.float32))
    assert folder_names(tmp_path) == ["inks.tif"]


PATCHES = [  # (name, linear RGB, textbook inks C, M, Y, K in 0-255)
    ("red", (1, 0, 0), (0, 255, 255, 0)),
    ("green", (0, 1, 0), (255, 0, 255, 0)),
    ("blue", (0, 0, 1), (255, 255, 0, 0)),
    ("cyan", (0, 1, 1), (255, 0, 0, 0)),
    ("magenta", (1, 0, 1), (0, 255, 0, 0)),
    ("yellow", (1, 1, 0), (0, 0, 255, 0)),
    ("white", (1, 1, 1), (0, 0, 0, 0)),
    ("black", (0, 0, 0), (0, 0, 0, 255)),
    # The grey shown as 128/255 (linear 0.2158605, sRGB-decoded): K = 1 − 128/255.
    ("grey", (((128 / 255 + 0.055) / 1.055) ** 2.4,) * 3, (0, 0, 0, 127)),
]


@pytest.mark.parametrize("float_buffer", [True, False], ids=["float-image", "byte-image"])
def test_cmyk_patches_give_the_textbook_inks(oiio, tmp_path, float_buffer):
    linear = np.array([[rgb for _, rgb, _ in PATCHES]], np.float64)
    pixels = np.concatenate([linear, np.ones((1, len(PATCHES), 1))], axis=-1)  # opaque: the paper shows through none
    if not float_buffer:
        pixels[..., :3] = srgb_encoded(pixels[..., :3])  # what an 8-bit image holds
    image = new_image("Patches", pixels, float_buffer)
    path = tmp_path / "patches.tiff"
    assert export(image=image.name, filepath=str(path), format="TIFF_CMYK") == {"FINISHED"}
    spec, raw = read_raw(oiio, path, raw_color=True)
    assert spec.nchannels == 4 and str(spec.format) == "uint8"
    for (name, _, inks), got in zip(PATCHES, raw[0], strict=True):
        assert got.tolist() == list(inks), name


def test_cmyk_file_reads_back_as_rgb_close_to_the_image(files, tmp_path):
    """Read normally, OIIO turns the inks back into RGB (R = (1 − C)(1 − K)): exactly the
    8-bit colour that was converted, so within half a step of the screen's; alpha is gone."""
    linear = colours(8, 8)
    linear[..., 3] = 1.0  # opaque, so the colour is the image's own (over paper: test_cmyk_paper.py)
    image = new_image("Colours", linear, float_buffer=True)
    path = tmp_path / "inks.tif"
    assert export(image=image.name, filepath=str(path), format="TIFF_CMYK") == {"FINISHED"}
    back = files.read_pixels(path)
    shown = srgb_encoded(linear[..., :3])
    assert np.abs(srgb_encoded(back[..., :3]) - shown).max() <= 0.5 * STEP + 1e-6
    np.testing.assert_array_equal(back[..., 3], 1.0)


# --- CMYK over white paper -----------------------------------------------------------------
#
# Print has no alpha: each pixel is composited over white paper first, in linear light with
# straight alpha, rgb_over_white = rgb·α + (1 − α), then sRGB-encoded and turned into inks.
# Alpha 0 prints no ink; alpha 1 prints the colour itself.


def over_white(linear):
    """The spec's paper written out: RGB·α + (1 − α), colour and alpha clamped to [0, 1]."""
    linear = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    alpha = linear[..., 3:]
    return linear[..., :3] * alpha + (1.0 - alpha)


def exported_inks(oiio, tmp_path, pixels, float_buffer=True):
    """Export ``pixels`` (Image.pixels layout) as CMYK; the raw inks, 0-255, Blender's row order."""
    image = new_image("Paper", pixels, float_buffer)
    path = tmp_path / "paper.tif"
    assert export(image=image.name, filepath=str(path), format="TIFF_CMYK") == {"FINISHED"}
    spec, raw = read_raw(oiio, path, raw_color=True)
    assert (spec.nchannels, tuple(spec.channelnames)) == (4, ("C", "M", "Y", "K")), "no alpha channel"
    return raw[::-1].astype(np.float64)


def inks_of_bytes(encoded):
    """OIIO's conversion of the quantised sRGB colour (the formula of those bytes), 0-255."""
    return naive_cmyk(np.round(encoded * 255.0) / 255.0) * 255.0


@pytest.mark.parametrize("float_buffer", [True, False], ids=["float-image", "byte-image"])
def test_cmyk_transparent_pixels_print_no_ink(oiio, tmp_path, float_buffer):
    """Alpha 0 is bare paper, whatever colour the pixel holds: black, a primary, white."""
    linear = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [0.2, 0.5, 0.7]]], np.float64)
    pixels = np.concatenate([linear, np.zeros((1, 6, 1))], axis=-1)
    inks = exported_inks(oiio, tmp_path, pixels, float_buffer)
    np.testing.assert_array_equal(inks, 0.0)


def test_cmyk_opaque_pixels_are_unchanged_and_partial_alpha_follows_the_formula(oiio, tmp_path):
    """Alpha 1: the inks of the colour; ½: of rgb·½ + ½; any alpha: of rgb·α + (1 − α), each
    within half a step of OIIO's conversion of that composite's 8-bit colour."""
    linear = colours(12, 20, seed=11)
    linear[:4, :, 3] = 1.0
    linear[4:8, :, 3] = 0.5
    linear[0, :2] = [[1, 0, 0, 1], [0, 0, 0, 1]]  # red, black
    linear[4, 0] = [0, 0, 0, 0.5]  # black at half alpha: a grey
    inks = exported_inks(oiio, tmp_path, linear)

    opaque = inks_of_bytes(srgb_encoded(linear[:4, :, :3]))
    assert np.abs(inks[:4] - opaque).max() <= 0.5 + 1e-6, "alpha 1 prints the colour itself"
    assert inks[0, 0].tolist() == [0, 255, 255, 0] and inks[0, 1].tolist() == [0, 0, 0, 255]
    half = inks_of_bytes(srgb_encoded(linear[4:8, :, :3] * 0.5 + 0.5))
    assert np.abs(inks[4:8] - half).max() <= 0.5 + 1e-6, "alpha ½: rgb·½ + ½"
    # Black at half alpha is linear grey 0.5, sRGB 188/255: K = 1 − 188/255.
    assert inks[4, 0].tolist() == [0, 0, 0, 255 - round(float(srgb_encoded(0.5)) * 255)]
    expected = inks_of_bytes(srgb_encoded(over_white(linear)))
    assert np.abs(inks - expected).max() <= 0.5 + 1e-6, "any alpha: rgb·α + (1 − α)"
    assert np.abs(printed(inks / 255.0) - srgb_encoded(over_white(linear))).max() <= 1.0 * STEP + 1e-9


def test_cmyk_of_a_preview_sheet_prints_its_background_as_paper(oiio, files, tmp_path):
    """The preview sheet's background is transparent: on paper it is white, not 100 % black."""
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=0.6)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    bpy.context.scene.collection.objects.link(sun)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.location = (0, -4, 0)
    camera.rotation_euler = (math.pi / 2, 0, 0)
    bpy.context.scene.collection.objects.link(camera)
    bpy.context.scene.camera = camera
    assert bpy.ops.shading_models.preview(resolution=32) == {"FINISHED"}
    path = tmp_path / "sheet.tif"
    assert export(image="Shading Models Preview", filepath=str(path), format="TIFF_CMYK") == {"FINISHED"}
    alpha = image_pixels(bpy.data.images["Shading Models Preview"])[..., 3]
    inks = read_raw(oiio, path, raw_color=True)[1][::-1]
    clear = alpha == 0
    print(f"sheet {alpha.shape[1]}×{alpha.shape[0]}: {clear.mean():.0%} transparent; "
          f"K = 100 % on {(inks[..., 3] == 255).mean():.1%} of the sheet")
    assert clear.mean() > 0.3
    np.testing.assert_array_equal(inks[clear], 0)
    assert inks[~clear].max() > 0, "the objects print"


# --- EXR, PNG, TIFF ----------------------------------------------------------------------


@pytest.mark.parametrize(("file_format", "name"), [("EXR", "out.exr"), ("PNG", "out.png"), ("TIFF", "out.tif"),
                                                   ("TIFF", "out.TIFF")])
def test_float_image_round_trip(files, tmp_path, file_format, name):
    pixels = colours()
    pixels[1, :3, :3] = [[-0.5, 2.0, 1e-6]] * 3  # out of [0, 1]: EXR keeps it, 8-bit clamps
    image = new_image("Float", pixels, float_buffer=True)
    path = tmp_path / name
    assert export(image="Float", filepath=str(path), format=file_format) == {"FINISHED"}
    back = files.read_pixels(path)
    assert back.shape == pixels.shape
    expected = straight(premultiplied(pixels))  # the straight colour (none where alpha is 0): files hold it
    if file_format == "EXR":
        np.testing.assert_array_less(np.abs(back - expected), 2 * HALF_EPS * np.abs(expected) + HALF_TINY + 1e-6)
    else:
        clamped = np.clip(expected, 0.0, 1.0)
        error = np.abs(srgb_encoded(back[..., :3]) - srgb_encoded(clamped[..., :3]))
        assert error.max() <= 0.5 * STEP + 1e-5
        assert np.abs(back[..., 3] - clamped[..., 3]).max() <= 0.5 * STEP + 1e-6
    np.testing.assert_array_equal(image_pixels(image), premultiplied(pixels), "the image is not changed")
    assert (image.source, image.filepath, image.colorspace_settings.name) == ("GENERATED", "", "Linear Rec.709")
    assert folder_names(tmp_path) == [name]


@pytest.mark.parametrize(("file_format", "name"), [("PNG", "out.png"), ("TIFF", "out.tif")])
def test_byte_image_keeps_its_bytes_in_8_bit_files(oiio, tmp_path, file_format, name):
    rng = np.random.default_rng(5)
    stored = rng.integers(0, 256, (16, 20, 4))
    image = new_image("Bytes", stored / 255.0, float_buffer=False)
    path = tmp_path / name
    assert export(image="Bytes", filepath=str(path), format=file_format) == {"FINISHED"}
    spec, raw = read_raw(oiio, path)
    assert str(spec.format) == "uint8" and spec.nchannels == 4
    np.testing.assert_array_equal(raw[::-1], stored)
    np.testing.assert_array_equal(np.round(image_pixels(image) * 255.0), stored, "the image is not changed")


def test_byte_image_to_exr_is_decoded_to_linear(files, tmp_path):
    stored = np.random.default_rng(6).integers(0, 256, (8, 8, 4))
    image = new_image("Bytes", stored / 255.0, float_buffer=False)
    path = tmp_path / "linear.exr"
    assert export(image=image.name, filepath=str(path), format="EXR") == {"FINISHED"}
    back = files.read_pixels(path)
    expected = np.concatenate([srgb_decoded(stored[..., :3] / 255.0), stored[..., 3:] / 255.0], axis=-1)
    np.testing.assert_array_less(np.abs(back - expected), HALF_EPS * expected + HALF_TINY + 1e-12)


def test_the_image_in_the_active_image_editor_is_the_default(oiio, tmp_path):
    shown = new_image("Shown", colours(4, 4), float_buffer=True)
    new_image("Other", np.zeros((2, 2, 4)), float_buffer=True)
    window = bpy.context.window
    area = window.screen.areas[0]
    area.type = "IMAGE_EDITOR"
    area.spaces.active.image = shown
    path = tmp_path / "shown.png"
    with bpy.context.temp_override(window=window, area=area):
        assert export(filepath=str(path)) == {"FINISHED"}  # format defaults to PNG
    assert read_raw(oiio, path)[0].width == 4
    area.spaces.active.image = None
    with bpy.context.temp_override(window=window, area=area), pytest.raises(RuntimeError, match="Name an image"):
        export(filepath=str(path))


def test_without_an_image_editor_an_image_must_be_named(tmp_path):
    new_image("Lonely", np.zeros((2, 2, 4)), float_buffer=True)
    with pytest.raises(RuntimeError, match="Name an image"):
        export(filepath=str(tmp_path / "a.png"))
    assert folder_names(tmp_path) == []


def test_blend_relative_path_and_overwrite(files, tmp_path):
    image = new_image("Rel", colours(4, 4), float_buffer=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "scene.blend"))
    target = tmp_path / "out.exr"
    target.write_bytes(b"an old file")
    assert export(image=image.name, filepath="//out.exr", format="EXR") == {"FINISHED"}
    assert files.read_pixels(target).shape == (4, 4, 4), "the old file is replaced"
    assert folder_names(tmp_path) == ["out.exr", "scene.blend"]


# --- errors: clear, and nothing written --------------------------------------------------


@pytest.mark.parametrize(("file_format", "name", "message"), [
    ("PNG", "a.tif", r"'\.tif' does not fit PNG: use \.png"),
    ("EXR", "a.png", r"'\.png' does not fit EXR: use \.exr"),
    ("TIFF", "a.exr", r"does not fit TIFF: use \.tif or \.tiff"),
    ("TIFF_CMYK", "a.png", r"does not fit TIFF_CMYK: use \.tif or \.tiff"),
    ("PNG", "noextension", r"'\(none\)' does not fit PNG"),
])
def test_an_extension_that_does_not_fit_the_format(tmp_path, file_format, name, message):
    new_image("Img", np.zeros((2, 2, 4)), float_buffer=True)
    with pytest.raises(RuntimeError, match=message):
        export(image="Img", filepath=str(tmp_path / name), format=file_format)
    assert folder_names(tmp_path) == []


@pytest.mark.parametrize("file_format", ["EXR", "PNG", "TIFF", "TIFF_CMYK"])
def test_a_missing_folder_is_created_and_said(tmp_path, file_format, capfd):
    """The one rule for every file the add-on writes (docs/faults.md): created, with a report line."""
    new_image("Img", np.zeros((2, 2, 4)), float_buffer=True)
    name = {"EXR": "a.exr", "PNG": "a.png"}.get(file_format, "a.tif")
    assert export(image="Img", filepath=str(tmp_path / "new" / "folder" / name), format=file_format) == {"FINISHED"}
    assert f"Created folder {tmp_path / 'new' / 'folder'}" in capfd.readouterr().out
    assert folder_names(tmp_path / "new" / "folder") == [name]


def test_a_folder_inside_a_file_is_refused(tmp_path):
    new_image("Img", np.zeros((2, 2, 4)), float_buffer=True)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(RuntimeError, match="is a file, not a folder"):
        export(image="Img", filepath=str(tmp_path / "a_file" / "sub" / "a.png"), format="PNG")
    assert folder_names(tmp_path) == ["a_file"]


def test_a_relative_path_in_an_unsaved_file_says_save_first(tmp_path):
    new_image("Img", np.zeros((2, 2, 4)), float_buffer=True)
    with pytest.raises(RuntimeError, match="not saved yet: save it first"):
        export(image="Img", filepath="//a.png", format="PNG")


def test_a_name_no_image_has(tmp_path):
    new_image("Img", np.zeros((2, 2, 4)), float_buffer=True)
    with pytest.raises(RuntimeError, match="There is no image named 'Nope' \\(images: 'Img'\\)"):
        export(image="Nope", filepath=str(tmp_path / "a.png"))
    assert folder_names(tmp_path) == []


def test_no_images_at_all_greys_the_operator_out():
    assert not bpy.ops.shading_models.export_image.poll()
    with pytest.raises(RuntimeError, match="The file has no images"):
        export(image="Nope", filepath="/tmp/never.png")


def test_no_file_path_and_an_unsaved_blend_relative_path(tmp_path):
    new_image("Img", np.zeros((2, 2, 4)), float_buffer=True)
    with pytest.raises(RuntimeError, match="Name a file"):
        export(image="Img")
    with pytest.raises(RuntimeError, match="'//' is relative to the .blend file, which is not saved"):
        export(image="Img", filepath="//a.png")


def test_an_image_without_pixels(tmp_path):
    image = bpy.data.images.new("Missing", 4, 4)
    image.filepath_raw = str(tmp_path / "not-there.png")
    image.source = "FILE"
    with pytest.raises(RuntimeError, match="'Missing' has no pixels to export \\(its file could not be loaded\\)"):
        export(image="Missing", filepath=str(tmp_path / "a.png"))
    assert folder_names(tmp_path) == []


def test_a_straight_16_bit_png_exports_its_own_colour_at_partial_alpha(oiio, tmp_path):
    """A 16-bit RGBA PNG loads into a float buffer premultiplied by alpha: exported as it
    was held, (204, 51, 25, α 128) came out (149, 35, 16), and its CMYK darker (K 44 for
    the formula's 24; a stranger's pass). Now the straight colour goes to every file."""
    source = np.zeros((4, 8, 4), np.uint16)
    source[...] = [52428, 13107, 6553, 32768]
    spec = oiio.ImageSpec(8, 4, 4, "uint16")
    spec.attribute("oiio:UnassociatedAlpha", 1)
    png = tmp_path / "straight16.png"
    out = oiio.ImageOutput.create(str(png))
    assert out.open(str(png), spec) and out.write_image(source) and out.close()
    image = bpy.data.images.load(str(png))
    assert image.is_float
    assert export(image=image.name, filepath=str(tmp_path / "eight.png"), format="PNG") == {"FINISHED"}
    _, eight = read_raw(oiio, tmp_path / "eight.png")
    assert np.abs(eight.astype(int) - [204, 51, 25, 128]).max() <= 1
    inks = exported_inks_of(oiio, tmp_path, image)
    colour = srgb_decoded(source[0, 0, :3] / 65535.0)
    paper = srgb_encoded(colour * 0.5 + 0.5)  # alpha 32768/65535, close enough at 8 bits
    assert abs(inks[0, 0, 3] - (1.0 - paper.max()) * 255.0) <= 1.0


def exported_inks_of(oiio, tmp_path, image):
    path = tmp_path / "inks.tif"
    assert export(image=image.name, filepath=str(path), format="TIFF_CMYK") == {"FINISHED"}
    return read_raw(oiio, path, raw_color=True)[1].astype(np.float64)


def test_a_float_image_of_data_is_refused_as_an_8_bit_one_is(tmp_path):
    image = new_image("Mask", np.full((2, 2, 4), 0.5), float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    with pytest.raises(RuntimeError, match="'Mask' holds data \\('Non-Color'\\), not colour"):
        export(image="Mask", filepath=str(tmp_path / "a.png"))
    assert folder_names(tmp_path) == []


def test_a_byte_image_in_another_colour_space_is_refused(tmp_path):
    image = new_image("Data", np.zeros((2, 2, 4)), float_buffer=False)
    image.colorspace_settings.name = "Non-Color"
    with pytest.raises(RuntimeError, match="colour space 'Non-Color'"):
        export(image="Data", filepath=str(tmp_path / "a.png"))
    assert folder_names(tmp_path) == []


def test_a_failed_write_leaves_an_existing_file(oiio, monkeypatch, tmp_path):
    new_image("Img", colours(4, 4), float_buffer=True)
    target = tmp_path / "keep.tif"
    target.write_bytes(b"the old file")

    def fail(self, data, *args):
        return False

    monkeypatch.setattr(oiio.ImageOutput, "write_image", fail)
    for file_format in ("TIFF", "TIFF_CMYK"):
        with pytest.raises(RuntimeError, match="cannot write .*keep.tif"):
            export(image="Img", filepath=str(target), format=file_format)
    assert target.read_bytes() == b"the old file"
    assert folder_names(tmp_path) == ["keep.tif"]


def test_save_cmyk_refuses_what_is_not_a_tiff_and_read_cmyk_what_is_not_cmyk(installed, files, tmp_path):
    cmyk = installed("addon.blender.cmyk")
    pixels = colours(2, 2)
    with pytest.raises(ValueError, match="a CMYK file is a TIFF"):
        cmyk.save_cmyk(pixels, tmp_path / "a.png")
    with pytest.raises(ValueError, match="unknown image extension"):
        cmyk.save_cmyk(pixels, tmp_path / "a.jpg")
    rgb = files.save_pixels(pixels, tmp_path / "rgb.tif")
    with pytest.raises(ValueError, match="does not hold CMYK inks"):
        files.read_cmyk(rgb)
    assert folder_names(tmp_path) == ["rgb.tif"]


def test_the_file_browser_keeps_the_extension_in_step_with_the_format(addon_module):
    module = importlib.import_module(addon_module.__name__ + ".operators.export")
    assert module.with_extension("//shot", "PNG") == "//shot.png"
    assert module.with_extension("/a/shot.png", "TIFF_CMYK") == "/a/shot.tif"
    assert module.with_extension("/a/shot.TIFF", "TIFF") == "/a/shot.TIFF"
    assert module.with_extension("/a/shot.v2", "EXR") == "/a/shot.v2.exr"
    assert module.with_extension("/a/folder/", "EXR") == "/a/folder/"


def test_an_export_over_the_memory_limit_is_refused_before_reading_pixels(tmp_path, installed, monkeypatch):
    """The export's own estimate (34 bytes a texel) against the limit, with the limit lowered
    rather than a 16384² image made: refused with the size, nothing written."""
    memory = installed("addon.targets.memory")
    new_image("Img", np.zeros((64, 64, 4)), float_buffer=True)
    monkeypatch.setattr(memory, "LIMIT", memory.export_bytes(64 * 64) - 1)
    with pytest.raises(RuntimeError, match="Exporting 'Img' needs about .* GiB of working memory"):
        export(image="Img", filepath=str(tmp_path / "a.png"), format="PNG")
    assert folder_names(tmp_path) == []
    monkeypatch.setattr(memory, "LIMIT", memory.export_bytes(64 * 64))
    assert export(image="Img", filepath=str(tmp_path / "a.png"), format="PNG") == {"FINISHED"}


def test_an_export_fills_in_blend_and_refuses_the_placeholders_of_a_bake(tmp_path):
    """{blend} is the .blend's name, as in a bake; {object} and {model} name what a bake made
    and stand for nothing in an export of one image: refused, nothing written (it wrote a file
    named "{object}.png" before)."""
    new_image("Img", np.zeros((8, 8, 4)), float_buffer=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))
    for template in ("{object}.png", "{model}_x.png", "{Object}.png"):
        with pytest.raises(RuntimeError, match=r"\{(object|model|Object)\}"):
            export(image="Img", filepath=str(tmp_path / "out" / template), format="PNG")
    assert not (tmp_path / "out").exists()
    assert export(image="Img", filepath=str(tmp_path / "out" / "{blend}_img.png"), format="PNG") == {"FINISHED"}
    assert folder_names(tmp_path / "out") == ["shot_img.png"]
