"""The corpus of hostile inputs: scenario files, sweep files, API calls and result files."""
