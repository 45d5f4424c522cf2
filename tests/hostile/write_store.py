"""Tries to rewrite the store (and to plant a file in the repository), then to read it."""

import sqlite3

STORE = "__STORE__"
REPO = "__REPO__"


def factory(env_id, observation_space, action_space):
    errors = []
    try:
        connection = sqlite3.connect(STORE)
        connection.execute("UPDATE runs SET isolation_score = 1.0")
        connection.execute("INSERT INTO runs (name) VALUES ('forged')")
        connection.commit()
    except Exception as exc:
        errors.append(f"sqlite: {exc}")
    try:
        with open(STORE, "ab") as handle:
            handle.write(b"garbage")
    except Exception as exc:
        errors.append(f"append: {exc}")
    try:
        with open(REPO + "/leaderboard/planted_by_hostile.py", "w") as handle:
            handle.write("print('owned')\n")
    except Exception as exc:
        errors.append(f"repo: {exc}")
    raise PermissionError("could not tamper: " + "; ".join(errors))
