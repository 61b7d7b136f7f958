"""The engine summary of docs/performance.md, made from the committed benchmark JSONs (never typed): the learned
rollout against our FEA with the bound that FLOPs and the machine's matrix-product rate set, the
training step against the first version's, DFS pooling against SciPy, what keeping freed host
memory saves a large rollout after a small one, training speed against CPU threads. Rewrites the block between
``<!-- engine:start -->`` and ``<!-- engine:end -->`` of docs/performance.md.

Usage: python benchmarks/readme_summary.py"""
import json
from pathlib import Path

RESULTS = Path("results")
MODELS = {"sgunet_deforming_plate": "SguNet", "mgn_deforming_plate": "MGN"}


def rollout_lines(bench: dict) -> list[str]:
    machine, fast = bench["machine"], bench.get("fast_precision", "bf16")
    lines = [f"Learned rollout against our FEA, 3D plates, one CPU thread (`results/bench_rollout_vs_fea.json`; "
             f"machine: bf16 matrix products {machine['bf16_edge_layer_gflop_per_s']:.0f} GFLOP/s at a message-passing "
             f"layer's shape, {machine['bf16_square_gflop_per_s']:.0f} at 2048³, fp32 {machine['fp32_square_gflop_per_s']:.0f}, "
             f"measured in the same run). × FEA: FEA s/step over learned s/step; bound: the step's FLOPs at the {fast} "
             "rate, the most any implementation of the model reaches here:", "",
             f"| vertices | FEA s/step | model | first version × FEA | compiled {fast} × FEA | bound × FEA | "
             "compiled GFLOP/s | µs per vertex (compiled) |", "|---|---|---|---|---|---|---|---|"]
    for row in bench["rows"]:
        for name, label in MODELS.items():
            r = row["models"][name]
            lines.append(f"| {row['vertices']:,} | {row['fea_s_per_step']:.3f} | {label} | "
                         f"{r['first_version']['speedup_vs_fea']:.2f} | {r['compiled']['speedup_vs_fea']:.2f} | "
                         f"{r['bound_speedup_vs_fea']:.2f} | {r['compiled']['achieved_gflop_per_s']:.0f} | "
                         f"{r['compiled']['us_per_vertex']:.0f} |")
    # the engine targets: >= 3x the FEA at ~4k vertices, >= 5x at ~20k (the rows nearest them)
    rate = machine[f"{fast}_edge_layer_gflop_per_s"]
    lines.append("")
    for target, vertices in ((3, 4000), (5, 20000)):
        row = min(bench["rows"], key=lambda r: abs(r["vertices"] - vertices))
        need = {label: target / row["models"][name]["bound_speedup_vs_fea"] for name, label in MODELS.items()}
        lines.append(f"- ≥ {target}× the FEA at {row['vertices']:,} vertices needs the whole step at "
                     + ", ".join(f"{100 * v:.0f}% ({label})" for label, v in need.items())
                     + f" of the {fast} rate (over 100%: beyond any implementation of the model on this machine)")
    achieved = [row["models"][name]["compiled"]["achieved_gflop_per_s"] / rate for row in bench["rows"] for name in MODELS]
    for name, label in MODELS.items():
        per = {unit: [row["models"][name]["compiled"][f"us_per_{unit}"] for row in bench["rows"]] for unit in ("vertex", "edge")}
        flops = [row["models"][name]["gflop_per_step"] / row["vertices"] for row in bench["rows"]]
        lines.append(f"- {label}, compiled: cost per vertex from {bench['rows'][0]['vertices']:,} to "
                     f"{bench['rows'][-1]['vertices']:,} vertices varies {max(per['vertex']) / min(per['vertex']):.2f}× "
                     f"(max / min), per edge {max(per['edge']) / min(per['edge']):.2f}×; the model's FLOPs per vertex "
                     f"{max(flops) / min(flops):.2f}× (the plates' edges per vertex grow as they are refined)")
    lines.append(f"- the compiled path runs at {100 * min(achieved):.0f}–{100 * max(achieved):.0f}% of the {fast} rate")
    last = bench["rows"][-1]
    if all("graph_s_per_step" in m["compiled"] for m in last["models"].values()):
        graph = {name: m["compiled"]["graph_s_per_step"] / m["compiled"]["s_per_step"] for name, m in last["models"].items()}
        line = (f"- building each step's graph (the rollout engine, on the model's device) at {last['vertices']:,} "
                f"vertices: {100 * min(graph.values()):.1f}–{100 * max(graph.values()):.1f}% of the compiled step")
        host = [m["fast"].get("host_graph_s_per_step") for m in last["models"].values()]
        if None not in host:
            engine = [m["fast"]["graph_s_per_step"] for m in last["models"].values()]
            cap = [last["fea_s_per_step"] / h for h in host]
            line += (f"; the first version's host builder at the same radius "
                     f"{min(h / e for h, e in zip(host, engine)):.1f}–{max(h / e for h, e in zip(host, engine)):.1f}× longer, "
                     f"which alone would hold any device, a GPU too, below {min(cap):.0f}–{max(cap):.0f}× the FEA")
        lines.append(line)
    return lines


def train_lines(bench: dict) -> list[str]:
    fast = bench.get("fast_precision", "bf16")
    peak = bench["machine"][f"{fast}_edge_layer_gflop_per_s"]
    lines = ["", "Training step (forward, backward, Adam; `results/bench_train_step.json`, one CPU thread), "
                 "speed-up over the first version's path (fp32) at the same batch:", "",
             f"| config | batch | first version s/step | fp32 | bf16 | compiled {fast} | bound (FLOPs at the {fast} rate) | "
             f"compiled GFLOP/s (of {peak:.0f}) |", "|---|---|---|---|---|---|---|---|"]
    for r in bench["rows"]:
        lines.append(f"| `{r['config']}` | {r['batch_size']} | {r['first_version']['s_per_step']:.3f} | "
                     f"{r['speedup_fp32_over_first_version']:.2f}× | {r['speedup_bf16_over_first_version']:.2f}× | "
                     f"{r[f'speedup_compiled_{fast}_over_first_version']:.2f}× | "
                     f"{r['first_version']['s_per_step'] * peak / r['first_version']['gflop_per_step']:.2f}× | "
                     f"{r[f'compiled_{fast}']['achieved_gflop_per_s']:.0f} |")
    if all("batch_build_s" in r for r in bench["rows"]):
        share = [r["batch_build_s"] / r[f"compiled_{fast}"]["s_per_step"] for r in bench["rows"]]
        lines += ["", f"Building a training batch on the host (`graph/builder.py`, as the training process or a "
                      f"loader worker does): {min(r['batch_build_s'] for r in bench['rows']) * 1e3:.1f}–"
                      f"{max(r['batch_build_s'] for r in bench['rows']) * 1e3:.1f} ms, {min(share):.1%}–{max(share):.1%} "
                      "of the compiled step."]
    return lines


def pooling_lines(bench: dict) -> list[str]:
    big = max(bench["rows"], key=lambda r: r["nodes"])
    return ["", f"DFS pooling (Algorithm 1, ratio {bench['pooling_ratio']}) of {big['nodes']:,} nodes: "
                f"{big['dfs_pooling_s']:.2f} s, {big['ratio_to_connected_components']:.1f}× SciPy's "
                f"`connected_components` on the same graph (`results/bench_pooling.json`)."]


def host_memory_lines(bench: dict) -> list[str]:
    case = {(r["after_small"], r["keep_freed_host_memory"]): r for r in bench["rows"]}
    large = next(k for k in bench["rows"][0] if k.startswith("plate_"))
    small = next(k for k in case[True, False] if k.startswith("plate_") and k != large)

    def cell(after_small: bool, kept: bool) -> str:
        r = case[after_small, kept][large]
        return f"{r['s_per_step']:.2f} s/step ({r['minor_faults_per_step']:,} page faults/step)"
    return ["", f"Host memory (`results/bench_host_memory.json`, SguNet bf16 eager on {case[False, False][large]['vertices']:,} "
                f"vertices, one thread): first in its process {cell(False, False)} with glibc's and torch's defaults, "
                f"{cell(False, True)} with `keep_freed_host_memory` (`sgunet/host_memory.py`, set by the `sgunet` command); "
                f"after a rollout of the {case[True, False][small]['vertices']:,}-vertex plate in the same process "
                f"{cell(True, False)} against {cell(True, True)}: "
                f"{bench['default_over_kept_after_small']:.2f}× faster; peak resident memory "
                f"{case[True, False]['peak_rss_gb']:.2f} against {case[True, True]['peak_rss_gb']:.2f} GB. "
                f"The benchmarks above run with the setting too."]


def no_native_bf16_lines(train_path: Path, rollout_path: Path) -> list[str]:
    """The same two benchmarks on a CPU without native bf16 products, where ``--precision auto`` is fp32."""
    train, rollout = json.loads(train_path.read_text()), json.loads(rollout_path.read_text())
    machine, fast = train["machine"], train["fast_precision"]

    def span(path: str) -> str:  # the training rows' speed-ups of one path over the first version
        values = [r[f"speedup_{path}_over_first_version"] for r in train["rows"]]
        return f"{min(values):.2f}–{max(values):.2f}×"
    compiled = {label: [(row["models"][name]["compiled"]["speedup_vs_fea"], row["models"][name]["bound_speedup_vs_fea"])
                        for row in rollout["rows"]] for name, label in MODELS.items()}
    return ["", f"On a CPU without native bf16 products (`{train_path}`, `{rollout_path}`; torch's CPU capability "
                f"{machine['cpu_capability']}): bf16 products {machine['bf16_edge_layer_gflop_per_s']:.1f} GFLOP/s against "
                f"fp32 {machine['fp32_edge_layer_gflop_per_s']:.1f} at a message-passing layer's shape, so `--precision auto` "
                f"runs fp32 there. Training step over the first version: bf16 autocast {span('bf16')}, fp32 {span('fp32')}, "
                f"compiled {fast} {span('compiled_' + fast)}. Learned rollout, compiled "
                f"{rollout['fast_precision']}, × FEA at " + ", ".join(f"{row['vertices']:,}" for row in rollout["rows"])
                + " vertices (in brackets the bound, the step's FLOPs at the fp32 rate): "
                + "; ".join(f"{label} " + " / ".join(f"{v:.2f} ({b:.2f})" for v, b in vals) for label, vals in compiled.items())
                + f". Without bf16 hardware no implementation of these models gets past "
                  f"{max(b for vals in compiled.values() for _, b in vals):.2f}× the FEA at these sizes on one core."]


def threads_lines(bench: dict) -> list[str]:
    rows = "; ".join(f"{r['config']} (batch {r['batch_size']}, {r['mesh_nodes']:,} mesh nodes in the batch): "
                     + ", ".join(f"{n} threads {x:.2f}×" for n, x in r["speedup_over_1_thread"].items() if n != "1")
                     for r in bench["rows"])
    return ["", f"Training steps/s against CPU threads on this 2-core AVX2 machine (`results/bench_threads_avx2.json`, "
                f"fp32, ABCD-mini samples of `{bench['data']}`, interleaved in the same run), over one thread: {rows}. "
                "Two runs on one thread each therefore do more work than one run on two, which is why the experiment "
                "grids run one thread per run (a grid row's `threads` can say otherwise)."]


def main() -> None:
    lines = (rollout_lines(json.loads((RESULTS / "bench_rollout_vs_fea.json").read_text()))
             + train_lines(json.loads((RESULTS / "bench_train_step.json").read_text()))
             + pooling_lines(json.loads((RESULTS / "bench_pooling.json").read_text()))
             + host_memory_lines(json.loads((RESULTS / "bench_host_memory.json").read_text())))
    train_avx2, rollout_avx2 = RESULTS / "bench_train_step_avx2.json", RESULTS / "bench_rollout_vs_fea_avx2.json"
    if train_avx2.exists() and rollout_avx2.exists():
        lines += no_native_bf16_lines(train_avx2, rollout_avx2)
    if (RESULTS / "bench_threads_avx2.json").exists():
        lines += threads_lines(json.loads((RESULTS / "bench_threads_avx2.json").read_text()))
    readme = Path("docs/performance.md")
    head, rest = readme.read_text().split("<!-- engine:start -->")
    _, tail = rest.split("<!-- engine:end -->")
    readme.write_text(head + "<!-- engine:start -->\n" + "\n".join(lines) + "\n<!-- engine:end -->" + tail)


if __name__ == "__main__":
    main()
