"""``sharp``, the command line: every subcommand turns the library's errors into one line on
stderr and exit code 2.
"""
