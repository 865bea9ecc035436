"""warpfly.render.gl reaches into pyrender's internals: a pyrender without one of them fails loudly, by name."""

import pyrender
import pytest

from warpfly.render import gl


def test_installed_pyrender_has_every_internal_we_patch():
    missing = [name for name, ok in gl.pyrender_internals().items() if not ok]
    assert missing == [], f"the installed pyrender lacks {missing}: see warpfly/render/gl.py"
    gl.check_pyrender()


@pytest.mark.parametrize("owner, attribute", [
    (pyrender.renderer, "glRenderbufferStorageMultisample"),
    (pyrender.renderer, "glRenderbufferStorage"),
    (pyrender.Renderer, "_read_main_framebuffer"),
])
def test_a_missing_function_is_named(monkeypatch, owner, attribute):
    monkeypatch.delattr(owner, attribute)
    with pytest.raises(gl.PyrenderMismatch, match=attribute):
        gl.check_pyrender()


@pytest.mark.parametrize("cls, attribute", [
    (pyrender.Renderer, "_main_fb"), (pyrender.Renderer, "_main_fb_ms"), (pyrender.Renderer, "_main_fb_dims"),
    (pyrender.Primitive, "_poses"), (pyrender.Primitive, "_positions"), (pyrender.Primitive, "_buffers"),
])
def test_a_missing_instance_attribute_is_named(monkeypatch, cls, attribute):
    """(as if a pyrender release had renamed what its __init__ sets)"""
    init = cls.__init__

    def renamed(self, *args, **kwargs):
        init(self, *args, **kwargs)
        delattr(self, attribute)

    monkeypatch.setattr(cls, "__init__", renamed)
    with pytest.raises(gl.PyrenderMismatch, match=f"pyrender.{cls.__name__}.{attribute}\\b"):
        gl.check_pyrender()


def test_offscreen_renderer_attributes_are_checked(monkeypatch):
    monkeypatch.setattr(gl, "_offscreen_attributes", lambda: ("_platform",))
    with pytest.raises(gl.PyrenderMismatch, match="pyrender.OffscreenRenderer._renderer"):
        gl.check_pyrender()
