"""The commands of ``topo-nao``, one module per group (the entry point, which turns every
outcome into its exit code, is ``app/cli.py``): the parser with every command's arguments
(``arguments``), what several commands print (``terminal``), the commands about scenario
and sweep files (``scenarios``: list, validate, schema), runs (``runs``: run, batch), the
Nao (``nao``: export, serve, play, dry-run), figures and videos (``views``: plot, render)
and the bench (``bench``). Each command is a function of the parsed arguments that returns
its exit code.
"""
