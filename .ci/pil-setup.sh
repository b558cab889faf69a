# Sourced by .ci/run: what the processor-in-the-loop test (tests/tests/pil.rs) and
# scripts/firmware-budget need on a clean machine (the PIL test is #[ignore]d by default and run
# by CI with --include-ignored, where a missing QEMU or thumb target is a failure).
if ! command -v qemu-system-arm >/dev/null 2>&1; then
  apt-get update
  apt-get install -y qemu-system-arm
fi
# gcc builds the project's QEMU instruction-count plugin (tools/qemu-insn-count, no extra headers).
command -v gcc >/dev/null 2>&1 || apt-get install -y gcc
rustup target add thumbv7em-none-eabihf
