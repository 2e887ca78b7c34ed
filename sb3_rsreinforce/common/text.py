"""Docstrings as a terminal shows them: the command lines' ``--help``."""

import re


def plain_text(doc: str) -> str:
    """
    A reST docstring as a terminal shows it: ``:func:`~a.b```  as ``b``, ``` ``x`` ``` as ``x``, and a literal block's
    ``::`` as ``:``.
    """
    text = re.sub(r":[a-z]+:`~?([^`<]*?)(?: <[^>]*>)?`", lambda match: match.group(1).rsplit(".", 1)[-1], doc)
    text = re.sub(r"``([^`]*)``", r"\1", text)
    return re.sub(r"::$", ":", text, flags=re.M)
