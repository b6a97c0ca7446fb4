"""Training: the CBC policies on each world's data (``babyai``, ``tabletop``) over one shared loop
toolkit (``loop``), CLIPT (``clipt``) and the embedded backbone's pre-training (``backbone``)."""
