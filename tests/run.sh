#!/usr/bin/env bash
# The project's test command (the one README.md names): installs what the tests need when it
# can — a Vulkan driver for the render test, Mesa's software one on a machine without a GPU —
# then runs every test of the workspace. Extra arguments go to `cargo test`.
set -euo pipefail
cd "$(dirname "$0")/.."

has_vulkan_driver() {
  ls /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json >/dev/null 2>&1 &&
    ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'
}

if ! has_vulkan_driver; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "tests/run.sh: no Vulkan driver found; installing Mesa's software one" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update
    apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1
  else
    echo "tests/run.sh: the render test needs a Vulkan driver; on Debian or Ubuntu:" >&2
    echo "  sudo apt-get install -y mesa-vulkan-drivers libvulkan1" >&2
  fi
fi

cargo test --workspace "$@"
