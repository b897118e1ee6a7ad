#!/usr/bin/env python3
"""The project's size rules (issue 30): no C++ or Python source file over 800 lines, no C++
function over 120 lines. A function is a brace block opened right after a parameter list at
namespace or class scope; lambdas and blocks inside it count toward it. Exits 1 naming each
offender (path:line, its length), 0 when every file keeps the rules."""

import pathlib
import re
import sys

MAX_FILE_LINES = 800
MAX_FUNCTION_LINES = 120
FOLDERS = ["src", "include", "python", "tests", "bench", "fuzz", "examples", "scripts"]
SCOPE = re.compile(r"\b(namespace|class|struct|union|enum)\b[^()]*$")
SIGNATURE = re.compile(r"\)\s*(const|override|final|noexcept|mutable|&|&&|->\s*[\w:<>,\s*&]+|\s)*$")


def strip(text):
    """The text with comments, string and character literals blanked (newlines kept)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            k = text.find("(", i)
            delim = ")" + text[i + 2:k] + '"'
            j = text.find(delim, k)
            j = n if j < 0 else j + len(delim)
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:j]))
            i = j
        elif c in "\"'" and not (c == "'" and i > 0 and text[i - 1].isalnum()):  # 1'000 digit separators
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if text[j] == "\\" else 1
            out.append(c + " " * (min(j, n) - i - 1) + c)
            i = j + 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def long_functions(path):
    text = strip(path.read_text(encoding="utf-8", errors="replace"))
    text = "\n".join("" if line.lstrip().startswith("#") else line for line in text.split("\n"))
    stack = []  # per open brace: "scope", "function" or "block"
    head_start = 0  # where the text before the next brace begins
    found = []
    line = 1
    for i, c in enumerate(text):
        if c == "\n":
            line += 1
        elif c == "{":
            head = text[head_start:i]
            inside_function = any(kind[0] == "function" for kind in stack)
            if inside_function:
                kind = ("block", line)
            elif SCOPE.search(head.split(";")[-1]) or head.rstrip().endswith("="):
                kind = ("scope", line)
            elif SIGNATURE.search(head.rstrip()) or re.search(r"\)\s*:\s*[\w:]+\s*[({]", head):
                kind = ("function", line)
            else:
                kind = ("scope", line)  # an initializer or extern "C" block at namespace scope
            stack.append(kind)
            head_start = i + 1
        elif c == "}":
            if stack:
                kind, start = stack.pop()
                if kind == "function" and line - start + 1 > MAX_FUNCTION_LINES:
                    found.append((start, line - start + 1))
            head_start = i + 1
        elif c == ";":
            head_start = i + 1
    return found


def self_check():
    """The detector on made-up sources: a function of 121 lines is found, one of 120 is not, nor
    a class, a namespace or an initializer; lambdas count toward their function."""
    import tempfile
    body = lambda k: "".join(f"  x += {i};\n" for i in range(k))
    cases = {
        "long.cpp": ("namespace a {\nint F(int x) {\n" + body(119) + "}\n}\n", [(2, 121)]),
        "fits.cpp": ("int G(int x) const {\n" + body(118) + "}\n", []),
        "class.hpp": ("struct S {\n  int v = 1;\n" + body(150).replace("x +=", "int y") + "};\n", []),
        "lambda.cpp": ("void H() {\n  auto f = [&](int x) {\n" + body(130) + "  };\n}\n", [(1, 134)]),
        "init.cpp": ("const int kTable[] = {\n" + "".join(f"  {i},\n" for i in range(200)) + "};\n", []),
    }
    with tempfile.TemporaryDirectory() as folder:
        for name, (text, expected) in cases.items():
            path = pathlib.Path(folder) / name
            path.write_text(text)
            got = long_functions(path)
            if got != expected:
                raise SystemExit(f"source_sizes: the detector is wrong on {name}: {got}, expected {expected}")


def main(root):
    self_check()
    root = pathlib.Path(root)
    problems = []
    for folder in FOLDERS:
        for path in sorted((root / folder).rglob("*")):
            if path.suffix not in {".cpp", ".hpp", ".h", ".py"} or not path.is_file():
                continue
            lines = path.read_text(encoding="utf-8", errors="replace").count("\n")
            rel = path.relative_to(root)
            if lines > MAX_FILE_LINES:
                problems.append(f"{rel}: {lines} lines (at most {MAX_FILE_LINES})")
            if path.suffix != ".py":
                for start, length in long_functions(path):
                    problems.append(f"{rel}:{start}: a function of {length} lines (at most {MAX_FUNCTION_LINES})")
    for p in problems:
        print(p)
    if not problems:
        print(f"source sizes: every file within {MAX_FILE_LINES} lines, every function within {MAX_FUNCTION_LINES}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2]))
