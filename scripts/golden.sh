#!/usr/bin/env bash
# Runs a fixed set of commands on the fixtures and the demo's outputs with
# the given binary and writes everything they print and write (stdout,
# stderr, exit code, output files) into a folder. Two binaries give the
# same behaviour when `diff -r` of their two folders is empty:
#   scripts/golden.sh OLD_BINARY /tmp/old; scripts/golden.sh NEW_BINARY /tmp/new
#   diff -r /tmp/old /tmp/new
# Used by issue 9 ("behaviour unchanged") and any refactor after it.
set -uo pipefail
bin=$(realpath "$1"); out=$2
fx=$(realpath "$(dirname "$0")/../fixtures")
rm -rf "$out"; mkdir -p "$out"; cd "$out"
n=0
run() { # run NAME ARGS...: stdout, stderr and exit code into NAME.*
  local name=$1; shift
  "$bin" "$@" >"$name.out" 2>"$name.err"; echo $? >"$name.rc"
  n=$((n + 1))
}
run demo demo --out demo
run params params --robot DB18
for m in kinematic pwm dc-motor dynamic; do
  for i in euler rk4 dopri5; do
    run "sim-$m-$i" simulate --model $m --integrator $i --scenario figure-eight --out "sim-$m-$i"
  done
done
run sim-imperfect simulate --scenario square-ccw --wheel-radius-left 0.0321 --baseline 0.104 \
  --slip 0.02,0 --slip-noise 0.01 --missed-pulse 0.01 --quadrature --encoder-rate 50 --out sim-imperfect
run sim-mcap simulate --scenario circle --out sim.mcap
run sim-cmds simulate --commands "$fx/duckie-commands.csv" --model pwm --out sim-cmds
run sim-bagcmds simulate --commands "$fx/duckie.bag" --model dc-motor --out sim-bagcmds
run sim-twist simulate --commands "$fx/duckie-commands.csv" --input twist --model kinematic --out sim-twist
for f in duckie.bag duckie-bz2.bag duckie-lz4.bag duckie-ros1.mcap duckie-cdr.mcap duckie-json.mcap; do
  run "info-$f" logs info "$fx/$f"
  run "export-$f" logs export "$fx/$f" --out "export-$f"
  run "odo-$f" odometry "$fx/$f" --truth "$fx/$f" --covariance 0.01,0.01
  run "odo-rx-$f" odometry "$fx/$f" --use-receive-time --pairing hold --method euler
done
run odo-mcap-out odometry "$fx/duckie.bag" --out odo.mcap
for meth in euler euler-new-heading midpoint exact; do
  run "odo-csv-$meth" odometry "$fx/duckie-encoders.csv" --truth "$fx/duckie-truth.csv" --method $meth
  run "odo-demo-$meth" odometry demo/square/encoders.csv --truth demo/square/truth.csv --method $meth --covariance 0.002,0.003 --out "odo-demo-$meth.csv"
done
run odo-paired odometry sim-dynamic-rk4/encoders.csv --truth sim-dynamic-rk4/truth.csv --robot DB18
run cal-ls calibrate least-squares --encoders sim-imperfect/encoders.csv --truth sim-imperfect/truth.csv --json
run cal-ls-files calibrate --out cal.toml --duckietown cal.yaml least-squares --encoders demo/figure-eight/encoders.csv --truth demo/figure-eight/truth.csv
run cal-ls-bag calibrate least-squares --encoders "$fx/duckie.bag" --truth "$fx/duckie.bag"
run cal-gt calibrate gain-trim --speed 0.3 --duration 5 --x 1.45 --y -0.2 --json
run kin-fwd kinematics forward --left 0.5 --right 0.3 --json
run kin-fwd-ws kinematics --robot DB18 forward --left 10 --right 12 --wheel-speed
run kin-inv kinematics inverse --v 0.3 --omega 1
run bad-odo odometry "$fx/duckie-truth.csv"
run bad-sim simulate --scenario nowhere --out x
run bad-cal calibrate least-squares --encoders sim-kinematic-rk4/encoders.csv --truth "$fx/duckie-truth.csv"
# Times printed by the demo and the bench vary: drop them.
sed -i -E 's/[0-9.]+ (ms|s|µs)\b/<time>/g' demo.out 2>/dev/null || true
echo "$n commands" >&2
