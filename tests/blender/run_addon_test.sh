#!/bin/sh
# Headless test of the Blender add-on (blender/inspire_addon) against a real `inspire serve`:
# Blender in background mode with the add-on enabled runs tests/blender/addon_test.py, which
# starts the server on a small generated library and drives the add-on's operators.
#
#   tests/blender/run_addon_test.sh <build dir>
# Exit 0 = pass, 1 = fail, 77 = skipped: Blender is absent and CI is not set (with CI set, a
# missing Blender fails: `make deps` installs it).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
source_dir=$(cd "$here/../.." && pwd)
build=$(cd "${1:-$source_dir/build}" && pwd)
blender=${BLENDER:-$(command -v blender || true)}
if [ -z "$blender" ]; then
  if [ -n "${CI:-}" ]; then echo "FAIL: blender is not installed (make deps installs it)"; exit 1; fi
  echo "SKIP: blender is not installed (apt-get install blender, or make deps)"; exit 77
fi
work="$build/blender-test"
mkdir -p "$work"
scripts=$(mktemp -d "${TMPDIR:-/tmp}/inspire-blender-scripts.XXXXXX")
trap 'rm -rf "$scripts"' EXIT
# The add-on installed the way a user installs it: a folder under the user's scripts/addons.
mkdir -p "$scripts/addons"
ln -s "$source_dir/blender/inspire_addon" "$scripts/addons/inspire_addon"
BLENDER_USER_SCRIPTS="$scripts" INSPIRE_EXE="${INSPIRE_EXE:-$build/inspire}" INSPIRE_TEST_WORK="$work" \
  "$blender" --background --factory-startup --addons inspire_addon --python-exit-code 1 \
  --python "$here/addon_test.py"
