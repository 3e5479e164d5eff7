"""The one error the model's command line turns into a one-line message and exit 2."""


class ModelInputError(Exception):
    """Bad input to `python -m ommdb_model`: the message names the input and the fix."""

    exit_code = 2
