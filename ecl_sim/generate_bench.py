"""``ecl bench generate``: generation throughput with 1 and 2 workers, and storage per
frame (PNG against JPEG)."""

from __future__ import annotations

import math
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ecl_sim import dataset as ds
from ecl_sim.generate import generate
from ecl_sim.producers import DEFAULT_SIZE


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * math.log10(255.0 ** 2 / mse)


BENCH_EPISODES = 16


def _per_worker_key(name: str, w: int) -> str:
    return f"{name}_{w}_worker" + ("s" if w != 1 else "")


def _throughput(summary: dict) -> dict:
    """A run's rates: ``traj_per_min`` counts from when its worker processes were ready
    (the one-off start-up, ``startup_s``, is excluded and reported apart); ``..._end_to_end``
    is over the whole wall time."""
    t = summary["timing"]
    working = summary["seconds"] - t["startup_s"]
    acc = summary["accepted"]
    return {"traj_per_min": round(acc / working * 60, 2) if working > 0 else None,
            "traj_per_min_end_to_end": summary["traj_per_min"],
            "seconds": summary["seconds"], "startup_s": t["startup_s"],
            "parent_s": t["parent_s"], "utilisation": t["utilisation"]}


def bench_generate(split: str = "train", episodes: int = BENCH_EPISODES,
                   width: int = DEFAULT_SIZE, height: int = DEFAULT_SIZE, seed: int = 0,
                   out: str | Path | None = None, workers: tuple[int, ...] = (1, 2),
                   scenes_root: str | Path | None = None) -> dict:
    """Throughput with 1 and 2 workers and storage per frame, measured on ``episodes``
    episodes of ``split`` (fresh output folders, so nothing is resumed).

    Returns ``traj_per_min_1_worker``, ``traj_per_min_2_workers`` (from when the workers
    are ready: process start, imports and env set-up are a one-off latency, reported as
    ``startup_s_*``; ``traj_per_min_end_to_end_*`` include it), ``speedup_2_workers``
    (and ``_end_to_end``), ``utilisation_*`` (workers' time in jobs over wall time x
    workers), ``parent_s_*`` (time the parent spent committing results),
    ``bytes_per_frame`` (PNG RGB + 16-bit depth + 16-bit instance, the default format),
    the RGB share of it, what JPEG q95 would take instead and its PSNR, and the
    acceptance figures.
    """
    result: dict = {"split": split, "episodes": episodes, "image_size": [height, width]}
    base = Path(out) if out else Path(tempfile.mkdtemp(prefix="ecl-bench-generate-"))
    try:
        first = None
        rates = {}
        for w in workers:
            s = generate(split, episodes, base / f"w{w}", workers=w, seed=seed, progress=False,
                         width=width, height=height, scenes_root=scenes_root)
            rates[w] = _throughput(s)
            result.update({_per_worker_key(k, w): v for k, v in rates[w].items()})
            first = first or s
        if 1 in rates and 2 in rates:
            for key in ("traj_per_min", "traj_per_min_end_to_end"):
                one, two = rates[1][key], rates[2][key]
                name = "speedup_2_workers" + key[len("traj_per_min"):]
                result[name] = round(two / one, 3) if one and two else None
        result.update(accepted=first["accepted"], rejected_by_reason=first["rejected_by_reason"],
                      expert_success_rate=first["expert_success_rate"],
                      expert_success_rate_attempted=first["expert_success_rate_attempted"],
                      bytes_per_frame=first["bytes_per_frame"],
                      frames_per_traj=(round(first["frames"] / first["accepted"], 1)
                                       if first["accepted"] else None))
        result.update(_rgb_codecs(base / f"w{workers[0]}", split))
    finally:
        if out is None:
            shutil.rmtree(base, ignore_errors=True)
    return result


def _rgb_codecs(root: Path, split: str) -> dict:
    """PNG against JPEG q95 (size, PSNR) on a sample of the RGB frames just written."""
    png, jpg, psnr = [], [], []
    for tdir in ds.trajectory_dirs(root, split):
        data = ds.load_trajectory(tdir, verify=False)
        for i in range(0, data["frames"], max(1, data["frames"] // 10)):
            rgb = ds.load_frame(tdir, i)["rgb"]
            png.append(len(ds.encode_rgb(rgb, "png")))
            j = ds.encode_rgb(rgb, "jpg")
            jpg.append(len(j))
            psnr.append(_psnr(rgb, ds.decode_rgb(Path("jpg"), j)))
    if not png:
        return {}
    return {"rgb_png_bytes_per_frame": round(float(np.mean(png)), 1),
            "rgb_jpg95_bytes_per_frame": round(float(np.mean(jpg)), 1),
            "rgb_jpg95_psnr_db": round(float(np.mean(psnr)), 2), "rgb_format": "png"}
