"""An expert for tests/test_compnetx.py that hangs on one query, as a planner stuck in C++ does.
Kept apart from the test module so that the spawned workers import nothing heavy."""
import time


def no_setup() -> None:
    pass


def hang_on_second(task):
    query, _ = task
    if query.id == "q1":
        time.sleep(600)              # deaf to its budget
    return query.id, None, "no_solution"
