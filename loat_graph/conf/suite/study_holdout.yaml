# The `study` targets with twelve of its seen classes held out of training, for choosing on val
# what transfers to classes never trained on (docs/training.md, "Thirteenth sweep"), without
# reading the test's unseen classes. The held-out twelve are fixed by a rule, not by results:
# the 40 seen classes of `small` that are not in `hoz22`, in alphabetical order, every third from
# the first, the first twelve. Val episodes of `small` whose target is one of them (247 of 1000)
# stand in for unseen targets (`scripts/paired_test.py --split val --held-out study_holdout`).
# The pose model (target_prior=pose_model) was fit on every seen class, these included.
name: study_holdout
targets: [AlarmClock, AluminumFoil, BaseballBat, BasketBall, Book, Boots, Bottle, Bowl, Box, CD, CellPhone,
  Chair, Cloth, CoffeeMachine, Cup, DeskLamp, Dumbbell, FloorLamp, Footstool, Fork, Fridge, GarbageCan,
  HandTowel, Kettle, Knife, Laptop, Lettuce, LightSwitch, Microwave, Mug, Newspaper, Pan, PaperTowelRoll,
  Pencil, PepperShaker, Pillow, Plate, Plunger, Pot, Potato, RemoteControl, SaltShaker, ScrubBrush, Sink,
  SoapBottle, Spatula, Spoon, SprayBottle, Statue, StoveBurner, TableTopDecor, TeddyBear, Television,
  TennisRacket, TissueBox, Toaster, ToiletPaper, Tomato, Towel, Vase, WateringCan, WineBottle]
unseen: [AluminumFoil, Boots, CD, Dumbbell, HandTowel, Mug, Pencil, Plunger, ScrubBrush, Spoon, TableTopDecor,
  TissueBox]
