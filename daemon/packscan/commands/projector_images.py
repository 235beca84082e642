"""``packscan projector-images --config FILE OUT_DIR``: the DLPC350 flash images and LUT
layout for the configured pattern sequence (to program the projector's flash)."""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import PackscanError


def write_projector_images(cfg: dict, out_dir: Path) -> list[Path]:
    """Render every flash image of the configured sequence as a 24-bit PNG (flash index
    in the name) and ``layout.json`` (pattern -> image, pattern number, bit depth,
    invert). Returns the written files."""
    import cv2

    from ..capture.patterns import named_sequence, pattern_to_dict
    from ..devices import dlpc350
    from ..devices.factory import plan_from_config

    proj = cfg["projector"]
    size = (int(proj["dmd_size"][0]), int(proj["dmd_size"][1]))
    patterns = named_sequence(cfg["sequence"]["name"], size)
    plan = plan_from_config(proj, patterns)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for i, image in enumerate(plan.images):
        rgb = dlpc350.render_flash_image(image, size)
        path = out_dir / f"image_{plan.first_image + i:03d}.png"
        if not cv2.imwrite(str(path), rgb[..., ::-1]):  # OpenCV writes BGR
            raise PackscanError(f"{path}: cannot write the image")
        written.append(path)
    layout = {
        "format": "packscan-dlpc350-layout/1", "dmd_size": list(size),
        "sequence": cfg["sequence"]["name"], "exposure_us": plan.exposure_us,
        "period_us": plan.period_us, "image_lut": list(plan.image_lut),
        "entries": [{"pattern": pattern_to_dict(p), "lut_word": f"0x{e.word():06X}",
                     "bit_depth": e.bit_depth, "number": e.number, "invert": e.invert,
                     "buffer_swap": e.buffer_swap}
                    for p, e in zip(plan.patterns, plan.entries)],
    }
    path = out_dir / "layout.json"
    path.write_text(json.dumps(layout, indent=1) + "\n")
    return written + [path]


def _handler(args) -> int:
    from ..config.appliance import load_appliance

    cfg = load_appliance(args.config)
    files = write_projector_images(cfg, Path(args.out_dir))
    print(f"wrote {len(files) - 1} flash images and layout.json to {args.out_dir}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "projector-images", help="render the DLPC350 flash images for the configured sequence",
        description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="appliance config (TOML)")
    parser.add_argument("out_dir", help="folder for image_NNN.png and layout.json")
    parser.set_defaults(func=_handler)
