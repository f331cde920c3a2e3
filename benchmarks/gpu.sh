#!/usr/bin/env bash
# The GPU run of the benchmarks (issue 17 item 5): throughput, cutting, batch and gradients on the visible GPU,
# about 10 minutes in all, each result JSON (with the device in its "machine") under OUTDIR.
#
#   bash benchmarks/gpu.sh [OUTDIR]           # default benchmarks/results/gpu
#   PYTHON=/path/to/python bash benchmarks/gpu.sh
#   bash benchmarks/gpu.sh --cpu-smoke DIR    # the same plumbing on the CPU at tiny sizes (a check of this script)
#
# Needs a Python whose JAX sees the GPU (e.g. `pip install -e . "jax[cuda12]"`); without one it stops with exit 2
# instead of timing the CPU by mistake. Each benchmark runs under its own time limit (LIMIT_S, default 150 s);
# one that runs out is recorded as such in OUTDIR/summary.json and the others still run.
set -uo pipefail

here=$(cd "$(dirname "$0")" && pwd)
py=${PYTHON:-python}
limit=${LIMIT_S:-150}
smoke=0
if [[ "${1:-}" == "--cpu-smoke" ]]; then
    smoke=1
    shift
fi
out=${1:-$here/results/gpu}
mkdir -p "$out" || { echo "gpu.sh: cannot create the output folder $out" >&2; exit 2; }

backend=$("$py" -c "import jax; print(jax.default_backend())" 2>/dev/null) || {
    echo "gpu.sh: $py cannot import jax (set PYTHON to the Python of an environment with awj_jax installed)" >&2
    exit 2
}
if [[ $smoke == 0 && "$backend" != "gpu" ]]; then
    echo "gpu.sh: JAX's backend is '$backend', not 'gpu': install jax with CUDA (pip install \"jax[cuda12]\")" \
         "or use --cpu-smoke to check the script on the CPU" >&2
    exit 2
fi

if [[ $smoke == 1 ]]; then
    throughput=(--sizes 2000 --precisions float32 --steps 20)
    cutting=(--quick)
    batch=(--quick)
    gradients=(--steps 50 --modes step)
else
    # sizes where a GPU is past its fixed cost per step; the batch at the Monte Carlo widths
    throughput=(--sizes 20000 80000 320000 --precisions float32 float64 --steps 200)
    cutting=(--steps 300 --large 400000 --large-steps 100)
    batch=(--sizes 1 8 32 --steps 200)
    gradients=(--steps 1000 4000 --modes none step nested --max-gb 60)
fi

declare -A status
run() {  # run NAME ARGS...: one benchmark into OUTDIR/NAME.json under the time limit
    local name=$1
    shift
    local t0=$SECONDS
    echo "gpu.sh: $name ($*)" >&2
    (cd "$here" && timeout "$limit" "$py" "$name.py" "$@" --out "$out/$name.json") >"$out/$name.log" 2>&1
    local rc=$?
    local took=$((SECONDS - t0))
    case $rc in
        0) status[$name]="{\"status\": \"ok\", \"wall_s\": $took}" ;;
        124) status[$name]="{\"status\": \"out of time ($limit s)\", \"wall_s\": $took}" ;;
        *) status[$name]="{\"status\": \"failed (exit $rc, see $name.log)\", \"wall_s\": $took}" ;;
    esac
    echo "gpu.sh: $name: ${status[$name]}" >&2
}

run throughput "${throughput[@]}"
run cutting "${cutting[@]}"
run batch "${batch[@]}"
run gradients "${gradients[@]}"

"$py" - "$out" "$smoke" \
    "${status[throughput]}" "${status[cutting]}" "${status[batch]}" "${status[gradients]}" <<'EOF'
import json, os, sys, tempfile

out, smoke = sys.argv[1], sys.argv[2] == "1"
names = ["throughput", "cutting", "batch", "gradients"]
import jax

summary = {"benchmark": "gpu.sh", "cpu_smoke": smoke, "backend": jax.default_backend(),
           "devices": [f"{d.platform}:{d.id} {getattr(d, 'device_kind', '')}".strip() for d in jax.devices()],
           "runs": {n: json.loads(s) for n, s in zip(names, sys.argv[3:])}}
fd, tmp = tempfile.mkstemp(dir=out, suffix=".tmp")
with os.fdopen(fd, "w") as f:
    json.dump(summary, f, indent=2)
    f.write("\n")
os.replace(tmp, os.path.join(out, "summary.json"))
print(json.dumps(summary, indent=2))
EOF
