"""Probe: which nodes make a uniform program's error, each switched to another family in turn.

    python -m benchmarks.probe_node_errors sin_quadratic_bumps gaussian
    python -m benchmarks.probe_node_errors sin_quadratic_bumps gaussian --to box --by function

Prints the full-image L2 errors (against the scene's cached ground truth, at the benchmark's
480 x 320) of no AA and of the uniform program of FAMILY (with its largest value: the error
clips the image to [0, 1], so a blown-up pixel counts as white), then, for each group of nodes (each
node, or with `--by function` the nodes of each source function, such as `_lighting.py
(specular)`), the error with that group switched to family `--to` (default `none`: the node
runs on its inputs' means and passes no variance on), lowest first. A group whose switch takes
the error well below the uniform program's is where FAMILY's approximation goes wrong on this
scene; one that raises it is where FAMILY earns its keep. Nodes without a `--to` rule keep
FAMILY. Errors only: nothing is timed (one to three seconds per group to compile and render).
"""

from collections import defaultdict
from typing import Any, Sequence

from . import _probe


def node_groups(nodes: Sequence[Any], by: str, family: str) -> dict[str, list[int]]:
    """`{label: node indices}` of the nodes that have a rule of `family`: one group per node
    (`by="node"`, labelled by index, primitive and source line) or per source function
    (`by="function"`: the file and function of the source, line dropped)."""
    groups: dict[str, list[int]] = defaultdict(list)
    for node in nodes:
        if family not in node.families:
            continue
        if by == "node":
            label = f"{node.index} {node.primitive} {node.source}"
        else:
            where, _, function = node.source.partition(" ")
            label = f"{where.rpartition(':')[0] or where} {function}".strip()
        groups[label].append(node.index)
    return dict(groups)


def main(argv=None):
    from smoothjax import FAMILIES

    parser = _probe.parser(__spec__.name, __doc__)
    _probe.add_scene(parser)
    parser.add_argument("family", choices=FAMILIES, help="the uniform program's family")
    parser.add_argument("--to", choices=FAMILIES, default="none",
                        help="the family each group is switched to (default none)")
    parser.add_argument("--by", choices=("node", "function"), default="node",
                        help="switch one node at a time, or the nodes of one source function")
    parser.add_argument("--top", type=int, default=15, metavar="N",
                        help="print the N lowest and the 3 highest errors (default 15)")
    args = parser.parse_args(argv)
    _probe.fuse_as_benchmark()  # as the benchmark, before JAX starts its backend
    import jax
    import jax.numpy as jnp

    import smoothjax
    from smoothjax.render import SIGMA_PX

    scene, truth, plain = _probe.benchmark_frame(args.scene)
    probe = jnp.zeros((2, 2), jnp.float32)
    nodes = smoothjax.nodes(scene.fn, probe, probe, probe, sigma=(SIGMA_PX, SIGMA_PX),
                            argnums=(0, 1))

    def frame(genes: dict[int, tuple]):
        policy = smoothjax.Policy.from_genes(nodes, genes, default=args.family)
        smoothed = smoothjax.smooth(scene.fn, SIGMA_PX, argnums=(0, 1), policy=policy,
                                    key=jax.random.PRNGKey(0))
        return _probe.frame_of(smoothed)

    def error(genes: dict[int, tuple]) -> float:
        return _probe.error_of(frame(genes), truth)

    planes = frame({})()  # rendered once for both figures
    uniform = _probe.error_of(lambda: planes, truth)
    largest = max(float(jnp.max(jnp.abs(plane))) for plane in planes)
    print(f"{args.scene} ({len(nodes)} nodes): no AA L2 {_probe.error_of(plain, truth):.4f}; "
          f"uniform {args.family} L2 {uniform:.4f}, its largest |value| {largest:.3g} "
          "(the L2 clips to [0, 1])")
    groups = node_groups(nodes, args.by, args.to)
    rows = sorted((error({i: (args.to,) for i in members}), label)
                  for label, members in groups.items())
    print(f"each {args.by} switched to {args.to} ({len(rows)} {args.by}s), lowest L2 first:")
    shown = rows if len(rows) <= args.top + 3 else rows[:args.top] + [None] + rows[-3:]
    for row in shown:
        print("  ..." if row is None else f"  {row[0]:.4f} ({row[0] / uniform:5.2f}x)  {row[1]}")


if __name__ == "__main__":
    main()
