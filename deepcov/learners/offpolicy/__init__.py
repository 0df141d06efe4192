"""The one off-policy training loop (``loop``) and the pieces its learners share (``steps``)."""
