#!/usr/bin/env python3
"""Times the reference Stereo Anywhere (Python) on the pair depth_model_bench times.

    python3 bench/reference_sa_bench.py --upstream_dir=DIR [--weights=PATH]
        [--height=256] [--width=512] [--iters=32] [--threads=2]
        [--repeats=2] [--precision=fp32|bf16]

DIR is a checkout of https://github.com/bartn8/stereoanywhere (its
models/stereoanywhere package is imported from there; nothing of it is kept
here). The network is built with the configuration model/stereoanywhere runs
(the reference README's test command: aggregated mono volume, truncation at
0.98 with attenuation 0.9, 8 masks and volume channels, no extra hourglass,
vol_downsample 0). PATH is an official-format checkpoint (e.g.
shared/fixtures/stereoanywhere/stereoanywhere_seeded.pth); without it the
network keeps its random initialisation, as depth_model_bench without
--stereo_weights: the time does not depend on the weights. Inputs are
depth_model_bench's synthetic ones: batch 1, two random images and a
horizontal ramp as the left mono map, mirrored for the right. One forward is
what the reference's test script does per pair: replicate padding to
multiples of 32, the network in test mode under no_grad, the disparity
negated and cropped. bf16 is torch.autocast on the CPU, as the reference's
--mixed_precision. Prints key=value lines; reference_stereo_forward_ms is the
minimum over the repeats after one warm-up, reference_stereo_peak_rss_mb the
process's VmHWM at the end (weights included). Run it with the allocator
setting depth_server applies to itself (MALLOC_MMAP_MAX_=0
MALLOC_TRIM_THRESHOLD_=2147483647) to compare like with like.

The reference imports modules that scripts/install_packages.sh reference
does not install: timm and opt_einsum (not packaged for Debian; imported,
unused in this configuration), matplotlib (colour maps for visualisation
only) and kornia (not packaged either; its spatial_gradient gives the mono
normals). Where one is missing, a minimal stand-in is put in sys.modules
before the import; the installed module is used when there is one.
"""

import argparse
import contextlib
import importlib.util
import math
import os
import sys
import time
import types


def spatial_gradient(image, mode="sobel", order=1, normalized=True):
    """kornia.filters.spatial_gradient for the one call the reference makes:
    first-order central differences x[i+1] - x[i-1] along width and height,
    replicate borders, not normalised; B x C x H x W -> B x C x 2 x H x W."""
    import torch
    import torch.nn.functional as F

    if (mode, order, normalized) != ("diff", 1, False):
        raise NotImplementedError(
            f"spatial_gradient stand-in: mode={mode} order={order} normalized={normalized}")
    b, c, h, w = image.shape
    kernels = image.new_zeros(2, 1, 3, 3)
    kernels[0, 0, 1, 0], kernels[0, 0, 1, 2] = -1, 1  # d/dx
    kernels[1, 0, 0, 1], kernels[1, 0, 2, 1] = -1, 1  # d/dy
    padded = F.pad(image.reshape(b * c, 1, h, w), (1, 1, 1, 1), mode="replicate")
    return F.conv2d(padded, kernels).reshape(b, c, 2, h, w)


def install_stand_ins() -> None:
    def missing(name: str) -> bool:
        return name not in sys.modules and importlib.util.find_spec(name) is None

    def module(name: str, **attributes) -> types.ModuleType:
        stand_in = types.ModuleType(name)
        stand_in.__dict__.update(attributes)
        sys.modules[name] = stand_in
        return stand_in

    # Imported by the reference's modules, never called on the test path.
    if missing("timm"):
        module("timm")
    if missing("opt_einsum"):
        module("opt_einsum", contract=None)
    if missing("matplotlib"):
        module("matplotlib", cm=module("matplotlib.cm"), pyplot=module("matplotlib.pyplot"))
    # Called for the mono normals; the stand-in computes the same values.
    if missing("kornia"):
        module("kornia", filters=module("kornia.filters", spatial_gradient=spatial_gradient))


def peak_rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return math.nan


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--upstream_dir", required=True)
    parser.add_argument("--weights", default="")
    parser.add_argument("--height", type=int, default=256)
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument("--iters", type=int, default=32)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--precision", default="fp32", choices=["fp32", "bf16"])
    args = parser.parse_args()
    for name in ("height", "width", "iters", "threads", "repeats"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be at least 1")
    if not os.path.isfile(os.path.join(args.upstream_dir, "models", "stereoanywhere",
                                       "stereoanywhere.py")):
        parser.error(f"--upstream_dir={args.upstream_dir} is not a Stereo Anywhere checkout")

    install_stand_ins()
    sys.path.insert(0, args.upstream_dir)
    import torch
    import torch.nn.functional as F
    from models.stereoanywhere import StereoAnywhere

    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    # Passed explicitly: the reference's test.py declares the two use_* flags
    # store_true, so leaving them out there would build another network.
    config = types.SimpleNamespace(
        n_downsample=2, corr_radius=4, corr_levels=4, n_gru_layers=3,
        n_additional_hourglass=0, volume_channels=8, vol_n_masks=8, vol_downsample=0,
        use_truncate_vol=True, mirror_conf_th=0.98, mirror_attenuation=0.9,
        use_aggregate_stereo_vol=False, use_aggregate_mono_vol=True,
        normal_gain=10, lrc_th=1.0)
    model = StereoAnywhere(config)
    if args.weights:
        checkpoint = torch.load(args.weights, map_location="cpu")
        state = checkpoint.get("state_dict", checkpoint)
        model.load_state_dict({k.removeprefix("module."): v for k, v in state.items()},
                              strict=True)
    model.eval()

    # depth_model_bench's SyntheticInputs, batch 1.
    torch.manual_seed(0)
    height, width = args.height, args.width
    left, right = torch.rand(1, 3, height, width), torch.rand(1, 3, height, width)
    mono_left = torch.linspace(0, 1, width).view(1, 1, 1, width).expand(1, 1, height, width)
    mono_left = mono_left.contiguous()
    mono_right = mono_left.flip(3).contiguous()

    pad_h, pad_w = (32 - height % 32) % 32, (32 - width % 32) % 32
    pad = (pad_w // 2, pad_w - pad_w // 2, pad_h // 2, pad_h - pad_h // 2)
    autocast = (torch.autocast("cpu", dtype=torch.bfloat16) if args.precision == "bf16"
                else contextlib.nullcontext())

    def forward() -> torch.Tensor:
        with torch.no_grad():
            padded = [F.pad(x, pad, mode="replicate") for x in (left, right, mono_left, mono_right)]
            with autocast:
                flow_up, _ = model(*padded, iters=args.iters, test_mode=True)
            disparity = -flow_up.squeeze(1)
            return disparity[:, pad[2]:pad[2] + height, pad[0]:pad[0] + width]

    best = math.inf
    disparity = None
    for repeat in range(args.repeats + 1):
        start = time.perf_counter()
        disparity = forward()
        elapsed = (time.perf_counter() - start) * 1e3
        if repeat > 0:
            best = min(best, elapsed)
    shape = "x".join(str(d) for d in disparity.shape)
    print(f"reference_stereo_height={height}\nreference_stereo_width={width}\n"
          f"reference_stereo_batch=1\nreference_stereo_iters={args.iters}\n"
          f"reference_stereo_threads={args.threads}\n"
          f"reference_stereo_precision={args.precision}\n"
          f"reference_stereo_weights={args.weights or 'random'}\n"
          f"reference_stereo_output_shape={shape}\n"
          f"reference_stereo_output_dtype={str(disparity.dtype).removeprefix('torch.')}\n"
          f"reference_stereo_forward_ms={best:.1f}\n"
          f"reference_stereo_peak_rss_mb={peak_rss_mb():.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
