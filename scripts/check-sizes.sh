#!/usr/bin/env bash
# Checks code sizes in the product tree (tests aside): no function over 120 lines, no source file
# over 800 lines. Exceptions are listed, each with its reason, in scripts/size-allowlist.txt as
#   function <path> <name> <reason...>   or   file <path> <reason...>
# An allow-list entry that no longer matches anything is an error too, so the list stays short.
# Usage: check-sizes.sh [ROOT]. Prints one `path:line: message` per finding; exits 1 on any.
# Function extents come from universal-ctags (Debian universal-ctags; scripts/setup.sh installs it).
set -euo pipefail
root=${1:-"$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"}
cd "$root"
max_function=120
max_file=800
allow=scripts/size-allowlist.txt

command -v ctags >/dev/null || { echo "check-sizes: universal-ctags is not installed (run scripts/setup.sh)" >&2; exit 1; }
ctags --version 2>/dev/null | grep -q 'Universal Ctags' ||
    { echo "check-sizes: ctags is not Universal Ctags (run scripts/setup.sh)" >&2; exit 1; }

mapfile -t files < <(find runtime avatars config xr render -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' \) 2>/dev/null | sort)
((${#files[@]} > 0)) || { echo "check-sizes: no sources under $root" >&2; exit 1; }

py=$(cat <<'PY'
import json, sys
max_function, max_file, allow_path = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
files = sys.argv[4:]
allowed_functions, allowed_files, used = {}, {}, set()
try:
    with open(allow_path) as f:
        for number, line in enumerate(f, 1):
            words = line.split()
            if not words or words[0].startswith("#"):
                continue
            if words[0] == "function" and len(words) >= 4:
                allowed_functions[(words[1], words[2])] = number
            elif words[0] == "file" and len(words) >= 3:
                allowed_files[words[1]] = number
            else:
                print(f"{allow_path}:{number}: expected 'function PATH NAME REASON' or 'file PATH REASON'")
                sys.exit(1)
except FileNotFoundError:
    pass
findings = 0
for line in sys.stdin:
    try:
        tag = json.loads(line)
    except ValueError:
        continue
    if "end" not in tag or "line" not in tag:
        continue
    length = tag["end"] - tag["line"] + 1
    if length <= max_function:
        continue
    key = (tag["path"], tag["name"])
    if key in allowed_functions:
        used.add(("function",) + key)
        continue
    print(f"{tag['path']}:{tag['line']}: function {tag['name']} is {length} lines (at most {max_function}): split it into named steps")
    findings += 1
for path in files:
    with open(path, "rb") as f:
        n = f.read().count(b"\n")
    if n <= max_file:
        continue
    if path in allowed_files:
        used.add(("file", path))
        continue
    print(f"{path}:1: file is {n} lines (at most {max_file}): split it by concern")
    findings += 1
for key, number in allowed_functions.items():
    if ("function",) + key not in used:
        print(f"{allow_path}:{number}: stale entry: {key[0]} {key[1]} is no longer over {max_function} lines (remove it)")
        findings += 1
for path, number in allowed_files.items():
    if ("file", path) not in used:
        print(f"{allow_path}:{number}: stale entry: {path} is no longer over {max_file} lines (remove it)")
        findings += 1
if findings:
    print(f"check-sizes: {findings} finding(s)", file=sys.stderr)
    sys.exit(1)
print(f"check-sizes: OK ({len(files)} files; {len(allowed_functions) + len(allowed_files)} listed exceptions)")
PY
)
python3 -c "$py" "$max_function" "$max_file" "$allow" "${files[@]}" \
    < <(ctags --output-format=json --fields=+ne --kinds-c++=f -o - "${files[@]}" 2>/dev/null)
