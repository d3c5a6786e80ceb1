#!/usr/bin/env bash
# Renders `duckiebot report` pages in headless Chromium (when it is
# installed): each must load, hold its inline pictures, and give a
# screenshot. Usage: scripts/check_report.sh BIN OUTDIR
set -euo pipefail
bin=$1
out=$2
browser=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$browser" ]; then
    echo "check_report: no Chromium here, the browser check is skipped"
    exit 0
fi
here=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
"$bin" simulate --scenario square-ccw --out "$out/sim" 2>/dev/null
"$bin" report "$out/sim/encoders.csv" --truth "$out/sim/truth.csv" --imu "$out/sim/imu.csv" --out "$out/sim-report"
"$bin" report "$here/fixtures/duckie.bag" --gyro --truth "$here/fixtures/duckie.bag" --out "$out/bag-report"
for page in sim-report bag-report; do
    url="file://$out/$page/report.html"
    dom=$("$browser" --headless --no-sandbox --disable-gpu --dump-dom "$url" 2>/dev/null)
    svgs=$(grep -o "<svg" <<<"$dom" | wc -l)
    if [ "$svgs" -lt 5 ] || ! grep -q "<h2 id=\"timing\">" <<<"$dom"; then
        echo "check_report: $page did not render (its DOM has $svgs pictures)" >&2
        exit 1
    fi
    "$browser" --headless --no-sandbox --disable-gpu --window-size=1000,2400 \
        --screenshot="$out/$page.png" "$url" >/dev/null 2>&1
    test -s "$out/$page.png"
    echo "check_report: $page renders ($svgs pictures), screenshot $out/$page.png"
done
