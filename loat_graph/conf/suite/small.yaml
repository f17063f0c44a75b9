# The 62 pickupable iTHOR categories (protocol: target suites). The `unseen` ones are never
# training targets and only appear among the test targets.
name: small
targets: [AlarmClock, AluminumFoil, Apple, BaseballBat, BasketBall, Book, Boots, Bottle, Bowl, Box,
  Bread, ButterKnife, CD, Candle, CellPhone, Cloth, CreditCard, Cup, DishSponge, Dumbbell, Egg,
  Footstool, Fork, HandTowel, Kettle, KeyChain, Knife, Ladle, Laptop, Lettuce, Mug, Newspaper, Pan,
  PaperTowelRoll, Pen, Pencil, PepperShaker, Pillow, Plate, Plunger, Pot, Potato, RemoteControl,
  SaltShaker, ScrubBrush, SoapBar, SoapBottle, Spatula, Spoon, SprayBottle, Statue, TableTopDecor,
  TeddyBear, TennisRacket, TissueBox, ToiletPaper, Tomato, Towel, Vase, Watch, WateringCan,
  WineBottle]
unseen: [Apple, Bread, ButterKnife, Candle, CreditCard, DishSponge, Egg, KeyChain, Ladle, Pen,
  SoapBar, Watch]
