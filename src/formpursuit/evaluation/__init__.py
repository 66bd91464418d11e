"""Monte-Carlo evaluation of policies over scenarios (``evaluate``) and the figures of episodes and
training (``plots``)."""
