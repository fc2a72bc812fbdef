#!/usr/bin/env bash
# format_check: every tracked C++ file is laid out as .clang-format says. Uses clang-format 14, the
# version the tree is formatted with (requirements.txt pins its wheel into .venv): another major
# version lays some constructs out differently, so without 14 the test skips (exit 77) and says why.
#   tests/format/check_format.sh SOURCE_DIR [CLANG_FORMAT]
set -euo pipefail
src=$1
tool=${2:-}
for candidate in "$tool" "$src/.venv/bin/clang-format" clang-format-14 clang-format; do
  [[ -n $candidate ]] || continue
  path=$(command -v "$candidate" 2> /dev/null) || continue
  if "$path" --version | grep -q "version 14\."; then
    tool=$path
    break
  fi
  tool=
done
if [[ -z $tool ]]; then
  echo "format_check: skipped: no clang-format 14 (pip install -r requirements.txt puts one in .venv)"
  exit 77
fi
cd "$src"
mapfile -t files < <(git ls-files '*.cpp' '*.hpp' '*.h' '*.cc' 2> /dev/null || find src tests bench python -name '*.[ch]pp')
if ((${#files[@]} == 0)); then
  echo "format_check: found no C++ files under $src" >&2
  exit 1
fi
# One clang-format process for the whole tree; its diagnostics name each file that differs.
if ! report=$("$tool" --style=file --dry-run --Werror "${files[@]}" 2>&1); then
  mapfile -t bad < <(grep -oE '^[^:]+:[0-9]+:[0-9]+: error' <<< "$report" | cut -d: -f1 | sort -u)
  if ((${#bad[@]} == 0)); then
    echo "format_check: $tool failed:" >&2
    echo "$report" | head -20 >&2
    exit 1
  fi
  echo "format_check: ${#bad[@]} of ${#files[@]} files differ from .clang-format ($tool):" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "fix with: $tool -i ${bad[*]}" >&2
  exit 1
fi
echo "format_check: ${#files[@]} files follow .clang-format ($tool)"
