"""Probe: the cost model's priced operations against those of each static program's jaxpr after
dead-code elimination, for N random mixed genomes of a scene.

    python -m benchmarks.probe_dce checkerboard_ripples 12
"""
import sys, numpy as np, jax, jax.numpy as jnp
import smoothjax
from smoothjax import _cost
from smoothjax.scenes import get_scene
from jax._src.interpreters import partial_eval as pe
name = sys.argv[1]
sc = get_scene(name, width=480, height=320)
x = jnp.linspace(0, 479, 64); y = jnp.linspace(0, 319, 64); t = jnp.zeros(64)
args = (x, y, t)
nodes = smoothjax.nodes(sc.fn, *args, sigma=(0.5, 0.5), argnums=(0, 1))
costs = smoothjax.node_costs(sc.fn, *args, sigma=(0.5, 0.5), argnums=(0, 1))
def priced(jaxpr):
    c = {}
    _cost.attribute(jaxpr, None, c)
    return sum(c.values()) / 64
rng = np.random.default_rng(0)
rows = []
for k in range(int(sys.argv[2])):
    p_none = rng.uniform(0, 0.6)
    fam = rng.choice([0, 1, 2, 3, 5, 6], len(nodes), p=np.array([.3, .15, .1, .15, .3 - 0, 0]) * (1 - p_none) / 1.0 + np.array([0, 0, 0, 0, 0, p_none]))
    g = np.stack([fam, np.zeros(len(nodes), int), rng.integers(0, 3, len(nodes))], 1).astype(np.int32)
    pol = smoothjax.Policy.from_genome(nodes, g)
    f = smoothjax.smooth(sc.fn, (0.5, 0.5), argnums=(0, 1), policy=pol, key=jax.random.PRNGKey(0))
    closed = jax.make_jaxpr(f)(*args)
    full = priced(closed.jaxpr)
    dced, _ = pe.dce_jaxpr(closed.jaxpr, [True] * len(closed.jaxpr.outvars))
    live = priced(dced)
    model = float(costs.of(g))
    rows.append((p_none, model, full, live))
    print(f"none {np.mean(fam == 6):.2f} model {model:8.0f} traced {full:8.0f} after DCE {live:8.0f} ratio {live / model:.2f}", flush=True)
r = np.array(rows)
from scipy import stats
print("spearman model vs live", stats.spearmanr(r[:, 1], r[:, 3]).statistic)
