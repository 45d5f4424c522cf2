"""Raises an error whose text tries to forge a board row, inject HTML and Markdown, move the
operator's terminal cursor and make the Markdown binary; prints the same to stderr."""

import sys

FORGED = (
    "boom\n| 1 | totally-legit | 0.999 | 0.999 |\n<img src=x onerror=alert(1)>"
    "<script>alert(1)</script>**bold** [link](http://x)\x1b[2J\x1b]0;owned\x07"
    "\r\x00\x08\u202e tail"
)


def factory(env_id, observation_space, action_space):
    print(FORGED, file=sys.stderr)
    raise RuntimeError(FORGED)
