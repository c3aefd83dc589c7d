"""What each physics term costs in the step (a benchmark, not a test).

    python benchmarks/physics_cost.py [--device cuda:0] [--block 0.06] [--plane 0.03] [--steps 10] [--rounds 3]
                                      [--out FILE.md]

"Model only what a scene requires" (docs/design.md): the solver compiles its
kernels for the case's physics, so a term that is off is not run at all. This
benchmark shows the saving. On the same particles (a 3D block, periodic in y,
``--block`` million particles, and the true 2D channel of
``cases/solitary_e_2d.toml``, ``--plane`` million) it times whole steps
(``throughput.measure``: 3 warm-up steps, then ``--steps`` timed, device
synchronised) with the paper's scheme and with one term changed at a time:

- density diffusion Molteni-Colagrossi (no renormalised gradient, so no
  gradient pass) or off (no gradient pass and no diffusion term);
- mirrored ghost walls instead of the penalty force (one more stencil walk
  per reflection for the particles within delta of a wall);
- no walls at all (no wall loop: the fluid is then unconfined, which for a
  dozen steps changes nothing about the cost);
- Monaghan's artificial viscosity added (one more pair term in the
  derivative pass; not the paper's, viscosity.py).

Every variant is measured once per round, the rounds one after the other in
one process; the table gives the median time per step over the rounds, its
range, the particle-steps per second and the ratio to the paper's scheme (a
shared machine drifts: compare ratios within a table, and distrust a row
whose range is wide).
"""

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import throughput  # noqa: E402  (initialises Warp)

VARIANTS = (
    ("the paper's scheme (penalty walls, renormalised diffusion)", []),
    ("diffusion Molteni (no gradient pass)", ['physics.density_diffusion="molteni"']),
    ("diffusion off (no gradient pass, no term)", ['physics.density_diffusion="off"']),
    ("mirrored walls", ['physics.wall_model="mirror"']),
    ("no walls", ["physics.walls=[]"]),
    ("artificial viscosity (alpha = 0.01)", ['physics.viscosity="artificial"']),
)


def run(kind: str, maker, size: float, args) -> list[str]:
    """Table rows of every variant of one particle set: the median over ``args.rounds`` rounds of all variants."""
    times, count = {name: [] for name, _ in VARIANTS}, {}
    for k in range(args.rounds):
        for name, extra in VARIANTS:
            r = throughput.measure(maker(size * 1e6, args.precision, extra), args.device, args.steps)
            times[name].append(r["wall"] / r["steps"])
            count[name] = r["n"]
            print(f"round {k}: {kind}, {name}: {1e3 * times[name][-1]:.2f} ms per step", flush=True)
    rows, base = [], statistics.median(times[VARIANTS[0][0]])
    for name, _ in VARIANTS:
        per_step = statistics.median(times[name])
        rows.append(f"| {kind} | {name} | {count[name]:,d} | {1e3 * per_step:.2f} | "
                    f"{1e3 * min(times[name]):.2f} to {1e3 * max(times[name]):.2f} | {count[name] / per_step:.3g} | "
                    f"{per_step / base:.2f} |")
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda:0" if throughput.wp.get_cuda_device_count() else "cpu")
    ap.add_argument("--block", type=float, default=0.06, help="3D block size [million particles]; 0: none")
    ap.add_argument("--plane", type=float, default=0.03, help="2D channel size [million particles]; 0: none")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=3, help="rounds of all variants; the table gives medians")
    ap.add_argument("--precision", default="float32")
    ap.add_argument("--out")
    args = ap.parse_args()
    lines = [f"# distsph: the cost of each physics term, {throughput.card(args.device)}", "",
             f"Warp {throughput.wp.__version__}, commit {throughput.commit_id()}, {args.precision}, "
             f"{args.steps} timed steps after 3 warm-up steps; {args.rounds} rounds of the variants one after "
             "the other, medians.", "",
             "| particles set | variant | particles | ms per step | range over rounds [ms] | particle-steps/s | "
             "time / paper's |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for kind, maker, size in (("3D block, periodic y", throughput.block_case, args.block),
                              ("2D channel", throughput.channel2d_case, args.plane)):
        if size > 0:
            lines += run(kind, maker, size, args)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
