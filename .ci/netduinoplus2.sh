#!/usr/bin/env bash
# The STM32F4 build (firmware/ --features stm32f4) on QEMU's netduinoplus2 (an STM32F405): the
# board's USART2 on a pseudo-terminal, `dzlab pil --port` on the other end, and the trace must be
# dzlab run's, byte for byte (docs/guide/pil.md, "A real STM32F4 board").
#
# Usage: .ci/netduinoplus2.sh SCENARIO DURATION [extra dzlab pil options...]
# Needs: qemu-system-arm, target/release/dzlab, and the firmware built from SCENARIO:
#   (cd firmware && DZLAB_SCENARIO=../SCENARIO cargo build --release --features stm32f4)
# Writes target/ci-nd2-pil, target/ci-nd2-sim; with ND2_QEMU_LOG=1 also QEMU's log of what it does
# not model (unimplemented devices, bad accesses), target/ci-nd2-qemu.log, summarised at the end
# (off by default: with that log on, QEMU 7.2 stalled the link after ~100-400 samples in 3 of 3
# tries, never without it).
set -euo pipefail
scenario=$1
duration=$2
shift 2
elf=firmware/target/thumbv7em-none-eabihf/release/dzlab-firmware
out=target/ci-nd2-pil
sim=target/ci-nd2-sim
log=target/ci-nd2-qemu.log
mkdir -p target
rm -rf "$out" "$sim" "$log"
# USART1 to nothing, USART2 (the firmware's) to a new pseudo-terminal; QEMU prints its name.
qemu-system-arm -M netduinoplus2 -kernel "$elf" -nographic -monitor none -serial null -serial pty \
  ${ND2_QEMU_LOG:+-d guest_errors,unimp -D "$log"} > target/ci-nd2-qemu.out 2>&1 &
qemu=$!
trap 'kill "$qemu" 2>/dev/null || true; wait "$qemu" 2>/dev/null || true' EXIT
pts=
for _ in $(seq 100); do
  pts=$(grep -o '/dev/pts/[0-9]*' target/ci-nd2-qemu.out | head -n 1 || true)
  [ -n "$pts" ] && break
  sleep 0.1
done
[ -n "$pts" ] || { echo "QEMU gave no pseudo-terminal"; cat target/ci-nd2-qemu.out; exit 1; }
# The firmware's start-up (the bounded clock waits, slow on QEMU's unimplemented RCC) must be over
# before the hello: a hello sent before USART2 is on is lost.
sleep 3
target/release/dzlab pil "$scenario" --set duration="$duration" --no-plots --port "$pts" --out "$out" "$@"
target/release/dzlab run "$scenario" --set duration="$duration" --no-plots --out "$sim" > /dev/null
cmp "$out/trace.csv" "$sim/trace.csv"
cmp "$out/metrics.json" "$sim/metrics.json"
grep -q '"safe_commands_applied": 0' "$out/pil.json"
echo "netduinoplus2: $scenario, $duration s: dzlab pil over USART2 gives dzlab run's trace.csv and metrics.json"
# What QEMU does not model (its log of unimplemented devices and bad accesses), once each.
if [ -n "${ND2_QEMU_LOG:-}" ]; then
  sed -E 's/value 0x[0-9a-f]+/value …/' "$log" | sort | uniq -c | sort -rn | head -n 20
fi
