"""Imported only by the forkserver (it is in the preload list), never by the parent.

The forkserver forks every shard worker and gives each child the SIGINT handler it had when
its preloads finished. Ignoring SIGINT here means a worker ignores Ctrl-C from its very first
instruction, so a Ctrl-C sent to the whole process group (a terminal's) never kills the query in
flight and never turns it into a ``crash`` row: the parent alone decides how the run stops.
"""
import signal

signal.signal(signal.SIGINT, signal.SIG_IGN)
