# The two set-up-and-run commands of the README. Both install what they need first.
PYTHON ?= python3

.PHONY: install install-test demo test

install:
	$(PYTHON) -m pip install -q -e .

# TrackEval is installed without its declared dependencies: its wheel asks for the GUI build
# of OpenCV (clashing with opencv-python-headless), pycocotools and matplotlib, none of
# which its MOT metrics use. The tests use it only to check our scorer number for number.
install-test: install
	$(PYTHON) -m pip install -q -e '.[test,ray]'
	$(PYTHON) -m pip install -q --no-deps trackeval==1.3.0

demo: install
	mptjax demo

test: install-test
	$(PYTHON) -m pytest -q
