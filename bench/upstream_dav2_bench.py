#!/usr/bin/env python3
"""Times upstream Depth-Anything-V2 (Python) on the pair depth_model_bench times.

    python3 bench/upstream_dav2_bench.py --upstream_dir=DIR [--encoder=vitl]
        [--height=256] [--width=512] [--input_size=518] [--threads=2]
        [--repeats=2] [--precision=fp32|bf16]

DIR is a checkout of https://github.com/DepthAnything/Depth-Anything-V2 (its
depth_anything_v2 package is imported from there; nothing of it is kept
here). The network is randomly initialised, as depth_model_bench
--vfm_encoder does: the time does not depend on the weights. Both views of a
pair go through in one batch the way Stereo Anywhere's reference calls it:
bicubic resize of the float images to cover input_size (sides multiples of
14), ImageNet normalisation, the forward, bilinear resize back. bf16 is
torch.autocast on the CPU, as the reference's --mixed_precision. Prints
key=value lines; upstream_vfm_forward_ms is the minimum over the repeats after
one warm-up. Run it with the allocator setting depth_server applies to itself
(MALLOC_MMAP_MAX_=0 MALLOC_TRIM_THRESHOLD_=...) to compare like with like.
"""

import argparse
import contextlib
import math
import sys
import time


def covering_size(height: int, width: int, size: int) -> tuple:
    scale = max(size / height, size / width)

    def multiple(x: float) -> int:
        y = round(x / 14) * 14
        return y if y >= size else math.ceil(x / 14) * 14

    return multiple(scale * height), multiple(scale * width)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--upstream_dir", required=True)
    parser.add_argument("--encoder", default="vitl", choices=["vits", "vitb", "vitl"])
    parser.add_argument("--height", type=int, default=256)
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument("--input_size", type=int, default=518)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--precision", default="fp32", choices=["fp32", "bf16"])
    args = parser.parse_args()

    sys.path.insert(0, args.upstream_dir)
    import torch
    import torch.nn.functional as F
    from depth_anything_v2.dpt import DepthAnythingV2

    configs = {
        "vits": dict(features=64, out_channels=[48, 96, 192, 384]),
        "vitb": dict(features=128, out_channels=[96, 192, 384, 768]),
        "vitl": dict(features=256, out_channels=[256, 512, 1024, 1024]),
    }
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = DepthAnythingV2(encoder=args.encoder, **configs[args.encoder]).eval()
    images = torch.rand(2, 3, args.height, args.width)
    size = covering_size(args.height, args.width, args.input_size)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    autocast = (torch.autocast("cpu", dtype=torch.bfloat16) if args.precision == "bf16"
                else contextlib.nullcontext())

    def forward() -> None:
        with torch.no_grad(), autocast:
            x = (F.interpolate(images, size, mode="bicubic", align_corners=False) - mean) / std
            depth = model(x)
            F.interpolate(depth.float()[:, None], (args.height, args.width), mode="bilinear",
                          align_corners=False)

    best = math.inf
    for repeat in range(args.repeats + 1):
        start = time.perf_counter()
        forward()
        elapsed = (time.perf_counter() - start) * 1e3
        if repeat > 0:
            best = min(best, elapsed)
    print(f"upstream_vfm_encoder={args.encoder}\nupstream_vfm_input={size[0]}x{size[1]}\n"
          f"upstream_vfm_threads={args.threads}\nupstream_vfm_precision={args.precision}\n"
          f"upstream_vfm_forward_ms={best:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
