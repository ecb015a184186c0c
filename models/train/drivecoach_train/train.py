"""Train the expert CNN and export ONNX.

  PYTHONPATH=models/train python -m drivecoach_train.train --data out/dataset --out models/expert.onnx \
      [--epochs 18] [--batch 4] [--seed 0] [--dense 64,32] [--lr 1e-3] [--val-frac 0.1] ...

Trains only on manifest split == "train" maneuvers (a seeded set of whole train maneuvers
is held out as validation for the reduce-on-plateau lr schedule and best-epoch selection),
reports on split == "test".
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from . import data as D


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog="python -m drivecoach_train.train", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="dataset directory (manifest.json + MCAP files)")
    p.add_argument("--out", required=True, help="output ONNX path, e.g. models/expert.onnx")
    p.add_argument("--epochs", type=int, default=18)
    p.add_argument("--batch", type=int, default=4)
    p.add_argument("--seed", type=int, default=0, help="init, shuffling and validation carve-out")
    p.add_argument("--dense", default="64,32", help="hidden dense widths (the 1-unit linear output is added)")
    p.add_argument("--lr", type=float, default=1e-3, help="initial Adam learning rate")
    p.add_argument("--lr-factor", type=float, default=0.5, help="reduce-on-plateau factor")
    p.add_argument("--lr-patience", type=int, default=1, help="epochs without val improvement before reducing")
    p.add_argument("--lr-min", type=float, default=1e-5)
    p.add_argument("--val-frac", type=float, default=0.1, help="fraction of train maneuvers held out for validation")
    p.add_argument("--no-restore-best", action="store_true", help="export the last epoch instead of the best-val epoch")
    p.add_argument("--chunk", type=int, default=20000, help="optimizer steps per jitted lax.scan call")
    p.add_argument("--max-steps-per-epoch", type=int, default=0, help="cap (0 = full epoch); for smoke tests/benchmarks")
    p.add_argument("--no-pin", action="store_true",
                   help="do not pin to one CPU core (pinning makes batch-4 XLA CPU steps ~2-3x faster)")
    p.add_argument("--metrics-out", default="", help="also write the metrics/training JSON here")
    p.add_argument("--quiet", action="store_true")
    a = p.parse_args(argv)
    a.dense = [int(v) for v in a.dense.split(",") if v.strip()]
    if not a.dense or any(w <= 0 for w in a.dense):
        p.error("--dense needs positive widths, e.g. 64,32")
    return a


def pin_one_core() -> str:
    """Batch-4 steps are tiny; XLA's thread pool hopping between 2 busy cores costs more than it
    gives. Must run before JAX creates its threads (they inherit the affinity)."""
    if not hasattr(os, "sched_setaffinity"):
        return "unpinned"
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[-1]})
    return f"cpu{cpus[-1]}"


def r2(y, yhat) -> float:
    y = np.asarray(y, np.float64)
    ss = float(((y - y.mean()) ** 2).sum())
    return float(1.0 - ((y - yhat) ** 2).sum() / ss) if ss > 0 else float("nan")


def train(args, ds=None, log=print):
    """Returns dict(params, norm, metrics, training, ds). JAX is imported here (after pinning)."""
    import jax
    import jax.numpy as jnp
    import optax
    from jax.flatten_util import ravel_pytree

    from . import model as M

    if ds is None:
        ds = D.load_dataset(args.data, val_frac=args.val_frac, seed=args.seed, verbose=not args.quiet)
    norm = D.Normalisation.fit(ds.train)
    perms = ds.permutations

    def prep(split):
        x = D.to_matrices(split.features, perms)
        m, s = norm.matrices(perms)
        xn = ((x - m) / s).astype(np.float32)
        yn = ((split.target - norm.target_mean) / norm.target_std).astype(np.float32)
        return xn, yn

    Xf, yf = prep(ds.fit)
    Xv, yv = prep(ds.val) if len(ds.val) else prep(ds.fit)  # no val maneuvers: monitor fit loss
    n = len(yf)
    B = args.batch
    steps_per_epoch = n // B
    if args.max_steps_per_epoch:
        steps_per_epoch = min(steps_per_epoch, args.max_steps_per_epoch)
    if steps_per_epoch < 1:
        raise SystemExit(f"not enough fit samples ({n}) for batch {B}")

    key = jax.random.PRNGKey(args.seed)
    k_init, k_shuf = jax.random.split(key)
    params = M.init_params(k_init, args.dense)
    flat, unravel = ravel_pytree(params)  # one flat vector: Adam becomes a few fused ops per step
    n_params = int(flat.shape[0])
    opt = optax.inject_hyperparams(optax.adam)(learning_rate=args.lr)
    opt_state = opt.init(flat)

    def loss_fn(fp, xb, yb):
        pred = M.apply_normalized(unravel(fp), xb)[:, 0]
        return jnp.mean((pred - yb) ** 2)

    @jax.jit
    def run_chunk(fp, st, X, y, idx):
        def body(carry, ib):
            fp, st = carry
            loss, g = jax.value_and_grad(loss_fn)(fp, X[ib], y[ib])
            upd, st = opt.update(g, st, fp)
            return (optax.apply_updates(fp, upd), st), loss

        (fp, st), losses = jax.lax.scan(body, (fp, st), idx)
        return fp, st, jnp.sum(losses)

    @jax.jit
    def predict_n(fp, X):
        return M.apply_normalized(unravel(fp), X)[:, 0]

    def predict(fp, X, bs=8192):
        return np.concatenate([np.asarray(predict_n(fp, jnp.asarray(X[i:i + bs]))) for i in range(0, len(X), bs)]) \
            if len(X) else np.zeros(0, np.float32)

    Xf_d, yf_d = jnp.asarray(Xf), jnp.asarray(yf)
    lr = args.lr
    best = (float("inf"), flat, 0)
    bad_epochs = 0
    history = []
    t_start = time.time()
    train_seconds = 0.0
    log(f"fit samples {n}, val samples {len(yv)}, batch {B}, {steps_per_epoch} steps/epoch, "
        f"params {n_params} (dense {args.dense})")
    for epoch in range(1, args.epochs + 1):
        t0 = time.time()
        perm = np.asarray(jax.random.permutation(jax.random.fold_in(k_shuf, epoch), n))
        idx = perm[: steps_per_epoch * B].reshape(steps_per_epoch, B).astype(np.int32)
        opt_state.hyperparams["learning_rate"] = jnp.asarray(lr, jnp.float32)
        total = 0.0
        for c in range(0, steps_per_epoch, args.chunk):
            flat, opt_state, s = run_chunk(flat, opt_state, Xf_d, yf_d, jnp.asarray(idx[c:c + args.chunk]))
            total += float(s)
        t_train = time.time() - t0
        train_seconds += t_train
        train_loss = total / steps_per_epoch
        val_loss = float(np.mean((predict(flat, Xv) - yv) ** 2))
        dt = time.time() - t0
        rec = {"epoch": epoch, "train_mse_norm": train_loss, "val_mse_norm": val_loss, "lr": lr,
               "seconds": round(dt, 2), "steps_per_s": round(steps_per_epoch / t_train, 1)}
        history.append(rec)
        log(f"epoch {epoch:2d}/{args.epochs}  train {train_loss:.5f}  val {val_loss:.5f}  lr {lr:.2e}  "
            f"{dt:6.1f}s  {steps_per_epoch / t_train:7.0f} steps/s")
        if not np.isfinite(train_loss):
            raise SystemExit("training diverged (non-finite loss)")
        if val_loss < best[0] * (1 - 1e-4):
            best = (val_loss, flat, epoch)
            bad_epochs = 0
        else:
            bad_epochs += 1
            if bad_epochs > args.lr_patience - 1 and lr > args.lr_min:
                lr = max(lr * args.lr_factor, args.lr_min)
                bad_epochs = 0
    wall = time.time() - t_start
    chosen_epoch = args.epochs
    if not args.no_restore_best and best[2] > 0:
        flat, chosen_epoch = best[1], best[2]
    params = M.to_numpy(unravel(flat))

    def metrics_of(split):
        if not len(split):
            return None
        xn, yn = prep(split)
        pn = predict(flat, xn).astype(np.float64)
        pred = pn * norm.target_std + norm.target_mean
        y = split.target
        return {"mse_rad2": float(np.mean((pred - y) ** 2)), "r2": r2(y, pred),
                "mse_norm": float(np.mean((pn - yn) ** 2)),
                # the target min-max scaled to [0,1] with train-split min/max (one guess at the paper's scaling)
                "mse_minmax01": float(np.mean(((pred - y) / (ds.train.target.max() - ds.train.target.min())) ** 2)),
                "samples": int(len(y))}

    mt, mv, ms = metrics_of(ds.fit), metrics_of(ds.val), metrics_of(ds.test)
    metrics = {
        "mse_train_rad2": mt["mse_rad2"], "r2_train": mt["r2"],
        "mse_test_rad2": ms["mse_rad2"] if ms else None, "r2_test": ms["r2"] if ms else None,
        "mse_train_norm": mt["mse_norm"], "mse_test_norm": ms["mse_norm"] if ms else None,
        "mse_train_minmax01": mt["mse_minmax01"], "mse_test_minmax01": ms["mse_minmax01"] if ms else None,
        "mse_val_rad2": mv["mse_rad2"] if mv else None, "r2_val": mv["r2"] if mv else None,
        "target_std_train_rad": norm.target_std,
        "notes": "train = fit maneuvers (train split minus val); *_norm = MSE of the z-scored target "
                 "(= mse_rad2 / target_std^2); *_minmax01 = MSE of the target min-max scaled to [0,1]",
    }
    import optax as _ox
    import jaxlib
    training = {
        "framework": {"jax": jax.__version__, "jaxlib": jaxlib.__version__, "optax": _ox.__version__,
                      "numpy": np.__version__, "python": platform.python_version()},
        "epochs": args.epochs, "batch": B, "seed": args.seed, "loss": "MSE on z-scored target",
        "optimizer": {"name": "adam", "lr_initial": args.lr, "b1": 0.9, "b2": 0.999, "eps": 1e-8},
        "lr_schedule": {"type": "reduce_on_plateau", "monitor": "val_mse_norm (per epoch)",
                        "factor": args.lr_factor, "patience": args.lr_patience, "min_lr": args.lr_min},
        "validation": f"{len(ds.val.indices)} whole train maneuvers, seeded (seed {args.seed}), val_frac {args.val_frac}",
        "selected_epoch": chosen_epoch, "restore_best": not args.no_restore_best,
        "steps_per_epoch": steps_per_epoch, "total_steps": steps_per_epoch * args.epochs,
        "steps_per_s": round(steps_per_epoch * args.epochs / train_seconds, 1),
        "wall_time_s": round(wall, 1), "param_count": n_params, "history": history,
        "init": "glorot_uniform weights, zero biases",
    }
    log(f"done in {wall:.1f}s, {training['steps_per_s']} steps/s; selected epoch {chosen_epoch}; "
        f"train mse {mt['mse_rad2']:.3e} rad^2 r2 {mt['r2']:.4f}"
        + (f"; test mse {ms['mse_rad2']:.3e} rad^2 r2 {ms['r2']:.4f}" if ms else ""))
    return {"params": params, "norm": norm, "metrics": metrics, "training": training, "ds": ds}


def build_metadata(ds, norm, metrics, training, dense):
    from .export import INPUT_LAYOUT, MODEL_FORMAT, OUTPUT_DESC

    man = ds.manifest
    return {
        "drivecoach.format": MODEL_FORMAT,
        "feature_names": ds.feature_names,
        "feature_units": D.feature_units(ds.manifest),
        "permutations": ds.permutations.tolist(),
        "input_layout": INPUT_LAYOUT,
        "output": OUTPUT_DESC,
        "normalisation": norm.to_json(ds.feature_names),
        "speed_range_mps": D.speed_range_mps(ds.train, ds.feature_names),
        "dataset_seed": str(man.get("seed")),
        "dataset_split": {
            "train_maneuvers": len(ds.train.indices), "test_maneuvers": len(ds.test.indices),
            "test_indices": ds.test.indices, "val_indices": ds.val.indices,
            "train_samples": len(ds.train), "test_samples": len(ds.test),
            "course": man.get("course"), "dataset_format": man.get("format"),
            "label": man.get("label", "wheel.angle_rad"), "label_kind": man.get("label_kind", "intended"),
            **({"perturbation": man["perturbation"]} if "perturbation" in man else {}),
            **({"generator": man["generator"]} if "generator" in man else {}),
        },
        "training": training,
        "metrics": metrics,
        "dense_widths": list(dense),
        "architecture": "NCHW [N,1,5,7] -> normalise -> Conv2x2(32) ELU -> Conv2x2(64) ELU -> Conv2x2(128) ELU "
                        f"-> Flatten(1024) -> " + " -> ".join(f"Dense({w}) ELU" for w in dense) + " -> Dense(1) linear "
                        "-> denormalise (rad)",
    }


def main(argv=None):
    args = parse_args(argv)
    pinned = "unpinned" if args.no_pin else pin_one_core()
    log = (lambda *a, **k: None) if args.quiet else (lambda *a, **k: print(*a, **k, flush=True))
    log(f"drivecoach_train: {pinned}")
    res = train(args, log=log)
    res["training"]["cpu"] = pinned
    from . import export as E

    meta = build_metadata(res["ds"], res["norm"], res["metrics"], res["training"], args.dense)
    model = E.build_model(res["params"], res["norm"], res["ds"].permutations, meta)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    E.save(model, args.out)
    log(f"wrote {args.out}")
    if args.metrics_out:
        with open(args.metrics_out, "w") as f:
            json.dump({"metrics": res["metrics"], "training": res["training"], "dense_widths": args.dense}, f, indent=2)
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
