#!/usr/bin/env python3
"""Lists the functions (and lambdas) of the modules and commands longer than a limit, in lines from
the opening brace's line to the closing brace's (issue 31: none over 120 lines apart from data
tables and opcode switches). Usage: scripts/long_functions.py [limit] [folders...]"""
import os
import re
import sys

CONTROL = re.compile(r'^\s*(\}\s*)?(if|for|while|switch|else|do|try|catch)\b')
SCOPE = re.compile(r'\b(namespace|struct|class|enum|union)\b[^;()]*\{\s*$')


def strip(line, state):
    """The line without comments and string/char literals; state carries a /* */ comment on."""
    out, i = [], 0
    while i < len(line):
        if state['block']:
            j = line.find('*/', i)
            if j < 0:
                return ''.join(out)
            state['block'], i = False, j + 2
            continue
        c = line[i]
        if line.startswith('//', i):
            break
        if line.startswith('/*', i):
            state['block'], i = True, i + 2
            continue
        if line.startswith('R"', i):
            m = re.match(r'R"([^(]*)\(', line[i:])
            if m:
                end = line.find(')' + m.group(1) + '"', i)
                if end < 0:
                    state['raw'] = ')' + m.group(1) + '"'
                    return ''.join(out)
                i = end + len(m.group(1)) + 2
                continue
        if c in '"\'':
            j = i + 1
            while j < len(line) and line[j] != c:
                j += 2 if line[j] == '\\' else 1
            i = j + 1
            out.append(c + c)
            continue
        out.append(c)
        i += 1
    return ''.join(out)


def functions(path):
    state = {'block': False, 'raw': None}
    stack = []  # (kind, start line, header)
    found = []
    pending = ''
    with open(path, encoding='utf-8', errors='replace') as f:
        lines = f.readlines()
    for n, raw in enumerate(lines, 1):
        if state['raw']:
            end = raw.find(state['raw'])
            if end < 0:
                continue
            raw, state['raw'] = raw[end + len(state['raw']):], None
        line = strip(raw, state)
        if line.strip().startswith('#'):
            continue
        for k, c in enumerate(line):
            if c == '{':
                head = (pending + ' ' + line[:k]).strip()
                if SCOPE.search(head + '{'):
                    kind = 'scope'
                elif CONTROL.match(line[:k]) or head.endswith(('else', 'do', 'try')):
                    kind = 'block'
                elif head.endswith(')') or re.search(r'\)\s*(const|override|noexcept|mutable|->\s*[\w:<>]+)?\s*$', head):
                    kind = 'function'
                else:
                    kind = 'block'
                stack.append((kind, n, head[-90:]))
                pending = ''
            elif c == '}':
                if stack:
                    kind, start, head = stack.pop()
                    outer = all(s[0] != 'function' for s in stack)
                    if kind == 'function' and outer:
                        found.append((n - start + 1, start, head))
                pending = ''
            elif c == ';':
                pending = ''
        if '{' not in line and '}' not in line:
            pending = (pending + ' ' + line.strip())[-300:]
        else:
            tail = re.split(r'[{};]', line)[-1]
            pending = tail.strip()
    return found


def main():
    limit = int(sys.argv[1]) if len(sys.argv) > 1 else 120
    roots = sys.argv[2:] or ['core', 'data', 'train', 'infer', 'eval', 'sweep', 'apps']
    rows = []
    for root in roots:
        for d, _, files in os.walk(root):
            for name in files:
                if name.endswith(('.cpp', '.h')):
                    p = os.path.join(d, name)
                    rows += [(length, p, start, head) for length, start, head in functions(p) if length > limit]
    for length, p, start, head in sorted(rows, reverse=True):
        print(f'{length:5d}  {p}:{start}  {head}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
