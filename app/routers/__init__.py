"""One router per resource; routes validate, call the manager or the library, and return."""
