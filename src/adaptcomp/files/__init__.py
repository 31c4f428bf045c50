"""What is read and written: scenario files and results."""
