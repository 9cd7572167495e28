"""The `sb3-uav` command line: the parser and subcommands (`commands`), `train` and `compare`."""
