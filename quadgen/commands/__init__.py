"""The handlers of the ``quadgen`` subcommands that live outside :mod:`quadgen.cli` (the command line layer).

``args``: the profile arguments and the usage error every subcommand shares; ``generate``: ``quadgen generate``
and ``quadgen evaluate``. A handler imports what its command runs inside itself, so ``quadgen --help`` stays fast.
"""
