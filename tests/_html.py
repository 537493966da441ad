"""The script elements of an HTML page, split where a browser splits them.

Python's ``html.parser`` ends a ``<script>`` at the first ``</script``; a
browser follows the WHATWG tokenizer's script data states, in which ``<!--``
followed by ``<script`` makes the next ``</script>`` part of the script
(https://html.spec.whatwg.org/multipage/parsing.html#script-data-state).
:func:`scripts` implements those states, and skips comments and the raw-text
elements, so a test sees the elements a browser runs.
"""

import re

#: Elements whose content is text up to their end tag (no tags inside).
RAW_TEXT = ("style", "title", "textarea", "xmp", "iframe", "noembed", "noframes", "noscript")
#: What ends a tag name in the tokenizer.
_NAME_END = "\t\n\f />"


def _tag_at(text: str, i: int, name: str) -> bool:
    """Whether ``text[i:]`` is ``name`` (any case) followed by a character that ends a tag name."""
    j = i + len(name)
    return text[i:j].lower() == name and j < len(text) and text[j] in _NAME_END


def script_end(text: str, i: int) -> int:
    """The index of the ``</script`` that ends the script whose content starts at ``i``.

    Raises
    ------
    ValueError
        The script never ends (the rest of the page is inside it).
    """
    state = "data"
    while i < len(text):
        if state == "data":
            i = text.find("<", i)
            if i < 0:
                break
            if text.startswith("</", i) and _tag_at(text, i + 2, "script"):
                return i
            if text.startswith("<!--", i):
                state, i = "escaped", i + 4
                dashes = len(text) - len(text[i:].lstrip("-"))
                if text.startswith(">", dashes):  # "<!-->", "<!--->": closed at once
                    state, i = "data", dashes + 1
                continue
            i += 1
        else:  # escaped or double escaped: "-->" returns to data
            if text.startswith("-->", i):
                state, i = "data", i + 3
            elif text.startswith("</", i) and _tag_at(text, i + 2, "script"):
                if state == "escaped":
                    return i
                state, i = "escaped", i + 2 + len("script")
            elif (state == "escaped" and text.startswith("<", i)
                  and _tag_at(text, i + 1, "script")):
                state, i = "double", i + 1 + len("script")
            else:
                i += 1
    raise ValueError("a <script> element that never ends: the rest of the page is script")


def scripts(page: str) -> list[str]:
    """The text of every ``<script>`` element of ``page``, in order."""
    out, i = [], 0
    start = re.compile(r"<!--|<(script|" + "|".join(RAW_TEXT) + r")(?=[\t\n\f />])", re.I)
    while (m := start.search(page, i)) is not None:
        if m.group() == "<!--":
            end = page.find("-->", m.end())
            i = len(page) if end < 0 else end + 3
            continue
        name = m.group(1).lower()
        body = page.index(">", m.end()) + 1
        if name == "script":
            end = script_end(page, body)
            out.append(page[body:end])
        else:
            end = re.compile(rf"</{name}(?=[\t\n\f />])", re.I).search(page, body)
            end = len(page) if end is None else end.start()
        i = end
    return out
