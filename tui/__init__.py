"""The terminal front end: the headless command line and the Textual app."""
