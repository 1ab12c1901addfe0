"""SAPIEN's camera shaders with the target's mask in the colour alpha.

The lost-target rule counts the target's pixels in the tracker's camera. Read from
SAPIEN's segmentation picture, that is a second readback per step (a 64 x 64 x 4 int32
picture) on top of the colour picture. With these shaders the one colour readback
carries both: the RGB channels are exactly those of SAPIEN's ``minimal`` (or
``default``) shader, and the alpha channel is ``255 * level / 16`` on pixels of render
bodies whose ``targetMask`` property is ``level`` (16 for the first target e-puck, one
less for each further target, 1 for distractor e-pucks; set by
:mod:`pz_activetrack.sim.scene`) and 0 elsewhere. Both equalities (image
and pixel count against the segmentation picture) are tested over random episodes of
setup 1, the obstacle setup and ``crowd_test`` in ``tests/test_mask_shader.py``.

The shaders are not copies kept in this repository: :func:`mask_shader_dir` derives one
from the shader of the SAPIEN that is installed, by the few edits in :data:`EDITS`
(and without the files in :data:`DROPPED`), into a cache folder
(``$PZ_ACTIVETRACK_CACHE``, else ``$XDG_CACHE_HOME/pz_activetrack``, else
``~/.cache/pz_activetrack``). If the installed shader no longer contains the lines
the edits expect (another SAPIEN version), it returns ``None`` and the world reads the
segmentation picture instead (same results, one readback more), with a warning.
:func:`read_rgba` reads a camera's frame as ``(H, W, 4)`` uint8 for either shader.

How the mask travels, per base shader:

* ``minimal``: one pass. SAPIEN's ``minimal`` shader draws the scene into a float
  G-buffer and then runs a full-screen composite pass that only blends in the
  environment's background (black: no environment map is set) and writes 8-bit colour.
  The derived shader writes the final pixel in the G-buffer pass itself, packed into one
  ``uint`` (``packUnorm4x8``: the same rounding to 8 bits as a ``unorm`` attachment),
  with the mask level as the alpha, and has no composite pass and no position /
  segmentation output. On lavapipe every pass has a fixed cost per frame that a 64 x 64
  frame does not amortise; without this one every env part of the benchmark ran faster,
  by 3-42 % in paired runs (docs/performance.md, "The one-pass camera shader"). Float
  outputs of that pass are alpha-blended by SAPIEN, which is why the mask cannot ride
  in a float colour's alpha there; the packed ``uint`` is not blended. The scenes have
  no translucent materials, so nothing else changes. The pass also leaves out the
  image-based lighting (two environment cube-map lookups per fragment): no scene here
  sets an environment map, so SAPIEN binds a black one and those terms add exactly
  zero, while on lavapipe they are about a sixth of a 64 x 64 frame's time
  (docs/performance.md, "Image-based lighting").
* ``default``: its deferred lighting pass stays; the G-buffer pass gets one more output,
  ``TargetMask`` (a ``targetMask`` field added to the per-object uniform block, which
  SAPIEN fills from ``RenderBodyComponent.set_property``), and the composite pass
  samples it and writes it as the output alpha (which nothing else uses).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import sapien

from .renderer import COLOR_PICTURE

MASK_PROPERTY = "targetMask"  # int in the shader's ObjectDataBuffer: the mask level (pz_activetrack.sim.scene)
SHADER_NAME = "target_mask"  # the folder; its parent holds "common" for the includes
PACKED_PICTURE = "PackedColor"  # the "minimal" derived shader's only colour output: RGBA8 in a uint32

_OBJECT_BUFFER = "  float transparency;\n  int shadeFlat;\n} objectDataBuffer;"
_OBJECT_BUFFER_MASKED = f"  float transparency;\n  int shadeFlat;\n  int {MASK_PROPERTY};\n}} objectDataBuffer;"

# level / 16: 16 (target_0) -> 1.0 (alpha 255), 16 - j for target j, 1 (distractors) -> alpha 16, 0 -> 0
_MASK_VALUE = f"float(objectDataBuffer.{MASK_PROPERTY}) / 16.0"  # the level as a [0, 1] channel
_MASK_OUTPUT = f"  outTargetMask = vec4(vec3({_MASK_VALUE}), 1.0);"

# The "minimal" G-buffer pass's image-based lighting: two lookups in the scene's environment
# cube map (and one in a BRDF table) per fragment. No scene of this package sets an
# environment map, so the map is SAPIEN's black default and the two terms add exactly 0.
IMAGE_BASED_LIGHTING = (
    "  color += diffuseIBL(diffuseAlbedo, wnormal);\n"
    "  color += specularIBL(fresnel, roughness,\n"
    "                       wnormal,\n"
    "                       mat3(cameraBuffer.viewMatrixInverse) * camDir);\n"
)

# Per base shader: (file, line(s) in SAPIEN's shader, replacement); see the module
# docstring for what each derived shader draws. The background stays cleared to 0.
EDITS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "minimal": (
        ("gbuffer.vert", _OBJECT_BUFFER, _OBJECT_BUFFER_MASKED),
        ("gbuffer.frag", _OBJECT_BUFFER, _OBJECT_BUFFER_MASKED),
        ("gbuffer.frag",
         "layout(location = 0) out vec4 outColorRaw;\n"
         "layout(location = 1) out ivec4 outPositionSegmentation;",
         f"layout(location = 0) out uint out{PACKED_PICTURE};"),
        ("gbuffer.frag",
         "  outColorRaw = vec4(clamp(pow(color, vec3(1/2.2)), vec3(0), vec3(1)), albedo.a);\n"
         "  outPositionSegmentation = ivec4(ivec3(inPosition * 1000), inSegmentation[1]);",
         f"  out{PACKED_PICTURE} = packUnorm4x8(vec4(clamp(pow(color, vec3(1/2.2)), vec3(0), vec3(1)),\n"
         f"                                    {_MASK_VALUE}));"),
        ("gbuffer.frag", IMAGE_BASED_LIGHTING, ""),
        ("shadow.vert", _OBJECT_BUFFER, _OBJECT_BUFFER_MASKED),
    ),
    "default": (
        ("object_set.glsl", _OBJECT_BUFFER, _OBJECT_BUFFER_MASKED),  # included by every pass
        ("gbuffer.frag",
         "layout(location = 6) out vec4 outEmission;",
         "layout(location = 6) out vec4 outEmission;\n"
         "layout(location = 7) out vec4 outTargetMask;"),
        ("gbuffer.frag",
         "  outSegmentation = inSegmentation;",
         "  outSegmentation = inSegmentation;\n" + _MASK_OUTPUT),
        ("composite0.frag",
         "layout(set = 0, binding = 7) uniform sampler2D samplerGbufferDepth;",
         "layout(set = 0, binding = 7) uniform sampler2D samplerGbufferDepth;\n"
         "layout(set = 0, binding = 8) uniform sampler2D samplerTargetMask;"),
        ("composite0.frag",
         "  outColor = clamp(outColor, vec4(0), vec4(1));",
         "  outColor = clamp(outColor, vec4(0), vec4(1));\n"
         "  outColor.a = texture(samplerTargetMask, inUV).x;"),
    ),
}

# Files of SAPIEN's shader that the derived one leaves out ("minimal": its composite pass).
DROPPED: dict[str, tuple[str, ...]] = {"minimal": ("composite0.frag", "composite.vert"), "default": ()}

_cached: dict[str, Path | None] = {}


def picture_name(base: str) -> str:
    """The picture holding the RGB + mask frame of the shader derived from ``base``."""
    return PACKED_PICTURE if base == "minimal" else COLOR_PICTURE


def read_rgba(camera, name: str) -> np.ndarray:
    """The camera's picture ``name`` as ``(H, W, 4)`` uint8: a packed picture's one ``uint32``
    per pixel (red in the low byte; SAPIEN hands it over in the first of four channels)
    split into its four bytes, or the colour picture, which :mod:`pz_activetrack.rendering.renderer`
    has SAPIEN read back as 8-bit RGBA."""
    picture = camera.get_picture(name)
    if name != PACKED_PICTURE:
        return picture
    packed = np.ascontiguousarray(picture[..., 0] if picture.ndim == 3 else picture, dtype=np.dtype("<u4"))
    return packed.view(np.uint8).reshape(*packed.shape, 4)


def sapien_shader_root() -> Path:
    """The ``vulkan_shader`` folder of the installed SAPIEN."""
    return Path(sapien.__file__).resolve().parent / "vulkan_shader"


def cache_root() -> Path:
    if os.environ.get("PZ_ACTIVETRACK_CACHE"):
        return Path(os.environ["PZ_ACTIVETRACK_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pz_activetrack"


def derive_sources(base_dir: Path, base: str = "minimal",
                   edits: tuple[tuple[str, str, str], ...] | None = None) -> dict[str, str] | None:
    """The edited files ({name: text}) of SAPIEN's shader ``base`` in ``base_dir``, or
    None if an edit's anchor is missing. ``edits``: another list than ``EDITS[base]``
    (a variant to compare the package's shader with)."""
    sources = {p.name: p.read_text() for p in sorted(base_dir.iterdir())
               if p.is_file() and p.name not in DROPPED[base]}
    for name, old, new in EDITS[base] if edits is None else edits:
        text = sources.get(name)
        if text is None or text.count(old) != 1:
            return None
        sources[name] = text.replace(old, new)
    return sources


def mask_shader_dir(base: str = "minimal") -> Path | None:
    """The folder of the shader derived from SAPIEN's ``base`` ("minimal" or "default"),
    made once per SAPIEN install, or None when the installed shader cannot be edited
    (see module docstring)."""
    root = sapien_shader_root()
    key = f"{root}:{base}"
    if key in _cached:
        return _cached[key]
    sources = derive_sources(root / base, base)
    if sources is None:
        return _fall_back(key, f"the installed SAPIEN's {base} shader differs from the one the target-mask "
                               "shader is derived from")
    try:
        _cached[key] = write_shader(base, sources)
    except OSError as exc:
        return _fall_back(key, f"cannot write the target-mask shader to {cache_root() / 'shaders'} ({exc}); "
                               "set PZ_ACTIVETRACK_CACHE to a writable folder")
    return _cached[key]


def write_shader(base: str, sources: dict[str, str]) -> Path:
    """The shader folder holding ``sources`` (from :func:`derive_sources`) in the cache, named
    by a digest of them and of SAPIEN's ``common`` includes, written once; raises OSError
    when the cache cannot be written."""
    root = sapien_shader_root()
    digest = hashlib.sha256()
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + sources[name].encode() + b"\0")
    for path in sorted((root / "common").iterdir()):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    home = cache_root() / "shaders" / f"{base}-{digest.hexdigest()[:16]}"
    _write_once(home, sources, root / "common")
    return home / SHADER_NAME


@contextlib.contextmanager
def shader_override(base: str, folder: Path) -> Iterator[None]:
    """Inside the block, scenes built for ``base`` use the derived shader in ``folder`` (from
    :func:`write_shader`) instead of the package's: how envs of two shader variants step
    side by side in one process. A world builds its scene, and
    with it its cameras and their shader, at its first reset; later resets keep them."""
    key = f"{sapien_shader_root()}:{base}"
    missing = key not in _cached
    saved = _cached.get(key)
    _cached[key] = Path(folder)
    try:
        yield
    finally:
        if missing:
            del _cached[key]
        else:
            _cached[key] = saved


def _fall_back(key: str, why: str) -> None:
    """Warn that target pixels come from the segmentation picture, remember it, return None."""
    warnings.warn(f"pz_activetrack: {why}; counting target pixels from the segmentation picture instead "
                  "(same results, one readback more per step)", RuntimeWarning, stacklevel=3)
    _cached[key] = None


def _write_once(home: Path, sources: dict[str, str], common: Path) -> None:
    """Write the shader folder (and the ``common`` folder it includes from) atomically."""
    if (home / SHADER_NAME).is_dir():
        return
    home.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=home.parent))
    try:
        (staging / SHADER_NAME).mkdir()
        for name, text in sources.items():
            (staging / SHADER_NAME / name).write_text(text)
        shutil.copytree(common, staging / "common")  # the shaders include "../common/*.glsl"
        try:
            staging.rename(home)  # atomic: another process may have made it meanwhile
        except OSError:
            if not (home / SHADER_NAME).is_dir():
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
