.PHONY: install lint typecheck format test test-slow bench

install:
	pip install torch==2.13.0 && pip install -e ".[dev]"

lint:
	ruff check . && ruff format --check .

# mypy over sb3_uav, envs/, tuning/ and experiments/ (pyproject.toml's [tool.mypy]).
typecheck:
	bash .ci/mypy.sh

format:
	ruff format . && ruff check --fix .

# The default suite: smoke budgets, minutes on two cores.
test:
	python -m pytest -q

# The tests marked slow: full training budgets, notebook runs, training subprocesses.
test-slow:
	python -m pytest -q -m slow

bench:
	python perf/env_throughput.py
