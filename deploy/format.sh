#!/usr/bin/env bash
# Formats direx's C++ sources with clang-format 14 (Debian 12's) and the repo's
# .clang-format.
#   deploy/format.sh          rewrites every file that is not formatted
#   deploy/format.sh --check  changes nothing, names each file that is not
#                             formatted and exits 1 if there is one (the
#                             `clang_format` test)
# The files: every *.h and *.cc that git tracks or would track (outside a git
# checkout: every one outside build*/ and node_modules/). DIREX_CLANG_FORMAT
# names another binary; it must be version 14, as other versions format
# differently.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
check=0
case "${1:-}" in
  --check) check=1 ;;
  "") ;;
  *) echo "usage: deploy/format.sh [--check]" >&2; exit 2 ;;
esac

tool="${DIREX_CLANG_FORMAT:-}"
if [[ -z "$tool" ]]; then
  tool="$(command -v clang-format-14 || command -v clang-format || true)"
fi
if [[ -z "$tool" ]]; then
  echo "format.sh: clang-format 14 not found (deploy/install.sh --with-test-tools installs it)" >&2
  exit 2
fi
if ! "$tool" --version | grep -q 'version 14\.'; then
  echo "format.sh: $tool is not clang-format 14: $("$tool" --version)" >&2
  exit 2
fi

cd "$root"
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.h' '*.cc' |
                       while read -r f; do [[ -f "$f" ]] && echo "$f"; done)
else
  mapfile -t files < <(find . \( -name 'build*' -o -name node_modules -o -name .git \) -prune -o \
                       \( -name '*.h' -o -name '*.cc' \) -type f -print | sed 's|^\./||' | sort)
fi

if [[ $check == 0 ]]; then
  printf '%s\0' "${files[@]}" | xargs -0 -n 20 "$tool" -i --style=file
  echo "format.sh: formatted ${#files[@]} files"
  exit 0
fi
# --dry-run --Werror reports "FILE:LINE:COL: error: code should be clang-formatted".
mapfile -t bad < <(printf '%s\0' "${files[@]}" |
  { xargs -0 -n 20 "$tool" --style=file --dry-run --Werror --ferror-limit=1 2>&1 || true; } |
  sed -n 's/^\(.*\):[0-9]*:[0-9]*: error: code should be clang-formatted.*/\1/p' | sort -u)
if ((${#bad[@]} > 0)); then
  echo "format.sh: ${#bad[@]} of ${#files[@]} files are not clang-formatted (run deploy/format.sh):"
  printf '  %s\n' "${bad[@]}"
  exit 1
fi
echo "format.sh: all ${#files[@]} files are clang-formatted"
