"""The image datablock "Lucent Result": linear float pixels at the scene's resolution, shown in an Image
Editor while the job runs."""
import os
from array import array

import bpy

IMAGE_NAME = "Lucent Result"


def result_image(width, height):
    """The "Lucent Result" image, float and linear, exactly width x height (made or resized)."""
    img = bpy.data.images.get(IMAGE_NAME)
    if img is not None and (img.source != "GENERATED" or not img.is_float):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(IMAGE_NAME, width=width, height=height, alpha=True, float_buffer=True)
    elif tuple(img.size) != (width, height):
        img.scale(width, height)
    for name in ("Linear", "Linear Rec.709"):  # Blender 3.x, 4.x
        try:
            img.colorspace_settings.name = name
            break
        except TypeError:
            continue
    return img


def load_exr(img, exr, folder, width=None, height=None):
    """Copies an EXR's pixels into `img`, resized to the EXR's size unless width/height are given (the
    final image is the film's size; a partial one may be a smaller preview). Returns (mean R, G, B)."""
    path = os.path.join(folder, ".lucent-result.exr")
    with open(path, "wb") as f:
        f.write(exr)
    tmp = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = tmp.size
        if w == 0 or h == 0:
            raise OSError("the server's image could not be read")
        pixels = array("f", bytes(4 * w * h * 4))
        tmp.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(tmp)
        os.remove(path)
    want = (width or w, height or h)
    if tuple(img.size) != (w, h):
        img.scale(w, h)
    img.pixels.foreach_set(pixels)
    if want != (w, h):
        img.scale(*want)
    img.update()
    n = w * h
    return tuple(sum(pixels[c::4]) / n for c in range(3))


def show(context, img):
    """Puts `img` in an Image Editor of the current screen, opening Blender's render view if there is
    none."""
    def editors():
        for window in context.window_manager.windows:
            for area in window.screen.areas:
                if area.type == "IMAGE_EDITOR":
                    yield area

    areas = list(editors())
    if not areas:
        try:
            bpy.ops.render.view_show("INVOKE_DEFAULT")
        except RuntimeError:
            return
        areas = list(editors())
    for area in areas[:1]:
        area.spaces.active.image = img
        area.tag_redraw()


def redraw(context):
    for window in context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "IMAGE_EDITOR":
                area.tag_redraw()
